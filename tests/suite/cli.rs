//! The command line: bad input gets one clear line and exit code 2; every
//! preset validates and runs; the default run writes recordings/loop.rrd.

use crate::common;

use std::process::Command;

use common::{ibrod, ibrod_ok};

fn bad(args: &[&str], must_contain: &[&str]) {
    let dir = common::tempdir();
    std::fs::write(dir.path().join("typo.toml"), "[rod]\ntwsit = \"4pi\"\n").expect("write");
    std::fs::write(dir.path().join("broken.toml"), "[rod\n").expect("write");
    std::fs::write(dir.path().join("a-file"), "x").expect("write");
    let out = ibrod(dir.path(), args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{args:?}: exit {:?}, stderr {err}",
        out.status.code()
    );
    assert_eq!(
        err.trim().lines().count(),
        1,
        "{args:?}: want one line, got {err}"
    );
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    assert!(
        !err.contains("os error"),
        "{args:?}: a bare OS error: {err}"
    );
    for s in must_contain {
        assert!(err.contains(s), "{args:?}: `{s}` not in: {err}");
    }
}

#[test]
fn unknown_presets_list_the_presets() {
    bad(&["run", "loops"], &["loops", "loop", "plectoneme", "helix"]);
}

#[test]
fn unreadable_and_malformed_scene_files() {
    bad(&["run", "missing.toml"], &["missing.toml"]);
    bad(&["run", "broken.toml"], &["broken.toml"]);
}

#[test]
fn unknown_keys_suggest_the_closest_key() {
    bad(&["run", "typo.toml"], &["rod.twsit", "rod.twist"]);
    bad(
        &["run", "--set", "fluid.viscosty=1"],
        &["fluid.viscosty", "fluid.viscosity"],
    );
    bad(&["run", "--set", "rod.twist"], &["KEY=VALUE"]);
}

#[test]
fn wrong_types_and_out_of_range_values_name_key_value_and_range() {
    bad(
        &["run", "--set", "rod.points=many"],
        &["rod.points", "many", "whole number"],
    );
    bad(
        &["run", "--set", "rod.twist=four"],
        &["rod.twist", "four", "number"],
    );
    for key in [
        "fluid.density",
        "fluid.viscosity",
        "rod.length",
        "rod.twist_modulus",
        "rod.stretch_modulus",
        "time.step",
        "time.end",
    ] {
        bad(&["run", "--set", &format!("{key}=0")], &[key, "positive"]);
        bad(&["run", "--set", &format!("{key}=-1")], &[key, "-1"]);
    }
    bad(
        &["run", "--set", "rod.bending_modulus=[0.3, -1]"],
        &["rod.bending_modulus", "positive"],
    );
    bad(
        &["run", "--set", "rod.shear_modulus=0"],
        &["rod.shear_modulus"],
    );
    bad(
        &["run", "--set", "rod.points=2"],
        &["rod.points", "2", "from 3"],
    );
    bad(&["run", "--set", "fluid.grid=33"], &["fluid.grid", "even"]);
    bad(
        &["run", "--set", "fluid.viscosity=nan"],
        &["fluid.viscosity", "positive"],
    );
    bad(
        &["run", "--set", "time.scheme=rk4"],
        &["time.scheme", "rk4", "euler", "midpoint"],
    );
    bad(
        &["run", "--set", "fluid.advection=maybe"],
        &["fluid.advection", "maybe", "on", "off", "auto"],
    );
    bad(
        &["converge", "--time-steps", "0.01,0.004"],
        &["--time-steps", "0.01,0.004", "half the previous"],
    );
    bad(
        &["converge", "--schemes", "euler,rk4"],
        &["time.scheme", "rk4", "midpoint"],
    );
    bad(
        &["run", "--set", "record.streams=[\"centreline\"]"],
        &["record.streams", "centerline"],
    );
    bad(&["run", "--set", "record.every=0"], &["record.every"]);
    bad(
        &["run", "--set", "rod.noise=-1e-4"],
        &["rod.noise", "-0.0001", "[0, 0.1]"],
    );
    bad(
        &["run", "--set", "rod.noise_seed=-3"],
        &["rod.noise_seed", "-3", ">= 0"],
    );
    bad(
        &["run", "--set", "rod.noise_seed=1.5"],
        &["rod.noise_seed", "whole number"],
    );
    bad(
        &["run", "--set", "rod.offset=[0.1, 0.2]"],
        &["rod.offset", "three numbers"],
    );
    bad(
        &["run", "--set", "rod.offset=[0, 0, 6]"],
        &["rod.offset", "6", "half the box"],
    );
    bad(
        &["validate", "--rows", "R1", "--set", "rod.twsit=1"],
        &["rod.twsit", "rod.twist"],
    );
}

#[test]
fn kernel_width_must_be_a_multiple_of_h_and_fit_the_grid() {
    bad(
        &["run", "--set", "kernel.width=0.2"],
        &["kernel.width", "0.2", "0.15625", "0.3125"],
    );
    bad(
        &["run", "--set", "fluid.grid=32"],
        &["kernel.width", "0.3125"],
    );
    bad(
        &[
            "run",
            "--set",
            "fluid.grid=16",
            "--set",
            "kernel.width=1.25",
        ],
        &["fluid.grid", "too small"],
    );
}

#[test]
fn a_rod_that_does_not_fit_in_the_box_is_refused() {
    bad(
        &["run", "--set", "rod.length=9.5"],
        &["rod.length", "fit in the box"],
    );
}

#[test]
fn outputs_that_cannot_be_written_are_refused_before_the_run() {
    bad(
        &["run", "--out", "a-file/run.rrd", "--steps", "1"],
        &["a-file"],
    );
    bad(
        &["run", "--out", "run.vtk", "--steps", "1"],
        &["run.vtk", ".rrd", ".mcap"],
    );
    bad(
        &["run", "--set", "record.outputs=[\"x.csv\"]"],
        &["record.outputs", "x.csv"],
    );
    // Every output flag, before any work: the flag, the path and the
    // reason in words, never a bare OS error.
    let under_a_file = "a-file is a file, not a folder";
    for (args, flag) in [
        (
            vec!["run", "--steps", "1", "--summary-json", "a-file/s.json"],
            "--summary-json",
        ),
        (
            vec!["run", "--steps", "1", "--checkpoint", "a-file/c.ckpt"],
            "--checkpoint",
        ),
        (
            vec![
                "run",
                "--steps",
                "1",
                "--set",
                "record.outputs=[\"a-file/x.rrd\"]",
            ],
            "record.outputs",
        ),
        (
            vec![
                "sweep",
                "loop",
                "--vary",
                "rod.twist=1pi",
                "--out",
                "a-file/r.jsonl",
            ],
            "--out",
        ),
        (
            vec![
                "sweep",
                "loop",
                "--vary",
                "rod.twist=1pi",
                "--csv",
                "a-file/r.csv",
            ],
            "--csv",
        ),
        (vec!["critical-twist", "--plot", "a-file/c.png"], "--plot"),
        (vec!["converge", "--plot", "a-file/c.png"], "--plot"),
        (vec!["validate", "--out", "a-file/v.jsonl"], "--out"),
        (vec!["render", "missing.mcap", "-o", "a-file/p.png"], "-o"),
        (vec!["plot", "missing.mcap", "-o", "a-file/p.png"], "-o"),
        (
            vec![
                "plot-sweep",
                "r.jsonl",
                "--x",
                "a",
                "--y",
                "b",
                "-o",
                "a-file/p.png",
            ],
            "-o",
        ),
    ] {
        bad(&args, &[&format!("{flag} a-file/"), under_a_file]);
    }
    bad(
        &["run", "--steps", "1", "--summary-json", "."],
        &["--summary-json .: is a folder"],
    );
}

#[test]
fn bad_flags_exit_with_2() {
    bad(&["run", "--until", "-3"], &["--until", "-3"]);
    bad(&["run", "--steps", "0"], &["--steps"]);
    bad(&["inspect", "missing.rrd"], &["missing.rrd"]);
    bad(
        &["render", "missing.mcap", "-o", "x.png"],
        &["missing.mcap"],
    );
    // Checked before the file is read: no allocation abort, no u32 overflow.
    bad(
        &[
            "render",
            "missing.mcap",
            "-o",
            "x.png",
            "--width",
            "4000000000",
        ],
        &["--width", "4000000000", "8192"],
    );
    bad(
        &["render", "missing.mcap", "-o", "x.png", "--height", "9000"],
        &["--height", "9000"],
    );
    // A kernel wider than the grid (its stencil size would overflow).
    bad(
        &["run", "--set", "kernel.width=1e300"],
        &["kernel.width", "1e300", "at most"],
    );
    // clap's own refusals name the flag.
    bad(
        &["run", "--steps", "-4"],
        &["--steps -4: must be a whole number >= 1"],
    );
    bad(
        &["render", "a.mcap", "-o", "x.png", "--width", "-5"],
        &["--width -5: must be a whole number of pixels >= 1"],
    );
    bad(&["sweep", "--threads", "x"], &["--threads", "x"]);
    bad(
        &["critical-twist", "--shard", "1/2"],
        &["--shard 1/2", "--out"],
    );
    bad(
        &["validate", "--shard", "2/2", "--out", "v.jsonl"],
        &["--shard", "2/2"],
    );
}

#[test]
fn every_preset_runs_a_few_steps_and_the_default_run_writes_loop_rrd() {
    let dir = common::tempdir();
    let list = ibrod(dir.path(), &["scenes"]);
    assert!(list.status.success());
    let names: Vec<String> = String::from_utf8_lossy(&list.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(String::from))
        .collect();
    assert!(names.len() >= 7, "{names:?}");
    for name in &names {
        ibrod_ok(
            dir.path(),
            &[
                "run",
                name,
                "--steps",
                "2",
                "--quiet",
                "--out",
                &format!("{name}.mcap"),
            ],
        );
        assert!(dir.path().join(format!("{name}.mcap")).exists());
    }
    let out = ibrod(dir.path(), &["--help"]);
    assert!(out.status.success());
    let out = ibrod_ok(dir.path(), &["run", "--steps", "3"]);
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(
        summary.contains("shape") && summary.contains("recordings/loop.rrd"),
        "{summary}"
    );
    assert!(dir.path().join("recordings/loop.rrd").exists());
}

#[test]
fn ctrl_c_stops_the_run_and_finishes_both_files() {
    let dir = common::tempdir();
    let child = Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(dir.path())
        .args([
            "run",
            "loop",
            "--set",
            "fluid.grid=32",
            "--set",
            "kernel.width=0.3125",
            "--until",
            "1000",
        ])
        .args(["--out", "i.mcap", "--out", "i.rrd", "--quiet"])
        // The first checkpoint tells that the run is stepping (no sleep
        // that a loaded machine could outlast).
        .args(["--checkpoint", "i.ckpt", "--checkpoint-every", "0.01"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    let started = std::time::Instant::now();
    while !dir.path().join("i.ckpt").exists() {
        assert!(
            started.elapsed().as_secs() < 120,
            "the run never checkpointed"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    // 130: stopped by a signal, resumable (docs/long-runs.md).
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    for f in ["i.mcap", "i.rrd"] {
        let rec = ibrod::playback::read_recording(&dir.path().join(f)).expect("readable");
        assert!(!rec.truncated, "{f} must be finished");
        assert!(rec.geometry.len() >= 2, "{f}: first and last frames");
    }
}

#[test]
fn time_settle_ends_a_run_at_rest_and_reports_one_that_is_not() {
    let dir = common::tempdir();
    let run = |scene: &str, until: &str| {
        let mut args = vec![
            "run",
            scene,
            "--set",
            "time.settle=1e-3",
            "--until",
            until,
            "--quiet",
            "--summary-json",
            "s.json",
        ];
        args.extend(common::SMALL);
        ibrod_ok(dir.path(), &args);
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join("s.json")).unwrap()).unwrap();
        (v["settled"].as_bool(), v["time"].as_f64().unwrap())
    };
    // A straight twisted rod at 16³ comes to rest at about 300 s, once the
    // swing of its twist about its rest value has died down.
    let (settled, t) = run("straight", "400");
    assert_eq!(settled, Some(true));
    assert!(t > 100.0 && t < 390.0, "settled at {t}");
    // The loop is still moving at 3 s: not settled, end time reached.
    let (settled, t) = run("loop", "3");
    assert_eq!(settled, Some(false));
    assert!((t - 3.0).abs() < 1e-9);
}

#[test]
fn rod_noise_is_reproducible_from_its_seed() {
    let dir = common::tempdir();
    let run = |seed: &str, name: &str| {
        let seed_set = format!("rod.noise_seed={seed}");
        let mut args = vec![
            "run",
            "loop",
            "--set",
            "rod.noise=1e-3",
            "--set",
            &seed_set,
            "--steps",
            "20",
            "--quiet",
            "--checkpoint",
            name,
        ];
        args.extend(common::SMALL);
        ibrod_ok(dir.path(), &args);
        let b = std::fs::read(dir.path().join(name)).expect("checkpoint");
        // The state between the header (which names the scene, seed
        // included) and the CRC (which covers the header).
        let n = 20 + u64::from_le_bytes(b[12..20].try_into().unwrap()) as usize;
        b[n..b.len() - 4].to_vec()
    };
    assert!(
        run("5", "a.ckpt") == run("5", "b.ckpt"),
        "same seed, same bits"
    );
    assert!(
        run("5", "a.ckpt") != run("6", "c.ckpt"),
        "another seed, another state"
    );
}

#[test]
fn converge_reports_the_finished_scheme_and_names_the_failed_level() {
    // At 32³ (c = h) dt = 0.1 s holds for the midpoint scheme to t = 6 s and
    // not for euler: midpoint's table is printed, euler's failure named.
    let dir = common::tempdir();
    let out = ibrod(
        dir.path(),
        &[
            "converge",
            "loop",
            "--set",
            "fluid.grid=32",
            "--set",
            "kernel.width=0.3125",
            "--set",
            "rod.points=60",
            "--steps",
            "0.1,0.05",
            "--schemes",
            "midpoint,euler",
            "--time",
            "6",
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stdout.contains("scheme midpoint") && stdout.contains("dt 1.00e-1 → dt 5.00e-2"),
        "{stdout}"
    );
    assert!(
        stderr.contains("scheme euler, level N = 32, M = 60, dt = 1e-1 s: unstable"),
        "{stderr}"
    );
}

/// The convergence preset, small: 16³, the kernel that fits it, 30 points.
const CONVERGE_SMALL: [&str; 8] = [
    "converge",
    "convergence",
    "--set",
    "fluid.grid=16",
    "--set",
    "kernel.width=0.625",
    "--set",
    "rod.points=30",
];

#[test]
fn converge_with_steps_measures_the_order_of_each_scheme() {
    let dir = common::tempdir();
    let mut args = CONVERGE_SMALL.to_vec();
    args.extend([
        "--steps",
        "0.02,0.01,0.005",
        "--time",
        "0.2",
        "--schemes",
        "euler,midpoint,trapezoidal",
        "--json",
        "--plot",
        "wp.png",
    ]);
    let out = ibrod_ok(dir.path(), &args);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let schemes = v["schemes"].as_array().expect("one study per scheme");
    assert_eq!(schemes.len(), 3);
    for (s, want) in schemes.iter().zip([2.0, 4.0, 4.0]) {
        assert_eq!(s["refines"], "step");
        let ratio = s["ratios"][0]["total"].as_f64().expect("ratio");
        assert!(
            (ratio - want).abs() < 0.3,
            "{}: ratio {ratio}, want about {want}",
            s["scheme"]
        );
    }
    // The work-precision plot draws a line of markers a scheme.
    let (_, _, rgb) = common::decode_png(&dir.path().join("wp.png"));
    for c in &ibrod::render::PALETTE[..3] {
        let n = rgb.chunks(3).filter(|p| p == c).count();
        assert!(n > 30, "scheme colour {c:?}: {n} pixels");
    }
}

#[test]
fn converge_with_kernel_cells_shrinks_the_kernel_with_the_grid() {
    // 16³ → 32³: with --kernel-cells 1 the finer level runs c = 0.3125 cm,
    // with the width fixed it keeps 0.625 cm; the differences must differ.
    let dir = common::tempdir();
    let run = |extra: &[&str]| {
        let mut args = CONVERGE_SMALL.to_vec();
        args.extend(["--grids", "16,32", "--time", "0.02", "--json"]);
        args.extend_from_slice(extra);
        let out = ibrod_ok(dir.path(), &args);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        let study = if v["schemes"].is_array() {
            v["schemes"][0].clone()
        } else {
            v
        };
        (
            study["kernel_cells"].clone(),
            study["differences"][0]["total"]
                .as_f64()
                .expect("one difference"),
        )
    };
    let (fixed_cells, fixed) = run(&[]);
    let (cells, follows) = run(&["--kernel-cells", "1"]);
    assert_eq!(fixed_cells, serde_json::Value::Null);
    assert_eq!(cells, serde_json::json!(1));
    assert!(
        (follows - fixed).abs() > 1e-6 * fixed.abs(),
        "the finer level kept the coarse kernel: {follows} vs {fixed}"
    );
}

#[test]
fn stability_rescore_scores_a_saved_map_and_refuses_a_foreign_line() {
    let dir = common::tempdir();
    // One measured row, as `ibrod stability --json` writes it, with a wrong
    // estimate: --rescore replaces it with today's.
    let map = dir.path().join("map.jsonl");
    let row = r#"{"scheme":"midpoint","modulus":54.0,"viscosity":0.01,"grid":32,"kernel_cells":1,"estimate":1.0,"stable":0.1063,"unstable":0.1159}"#;
    std::fs::write(&map, row).unwrap();
    let out = ibrod_ok(
        dir.path(),
        &["stability", "--rescore", map.to_str().unwrap(), "--json"],
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json line");
    let est = v["estimate"].as_f64().unwrap();
    let case: ibrod::study::stability::StabilityCase = serde_json::from_str(row).expect("case");
    let scene = ibrod::study::stability::case_scene(&case, 1.0).expect("scene");
    let today = ibrod::time_step::linear_stable_step(&scene.model);
    assert_eq!(est, today, "rescored estimate {est}, today's {today}");
    assert_eq!(v["stable"].as_f64(), Some(0.1063));
    // A line that is not a row: one line naming the flag, the file and the line.
    std::fs::write(&map, "{\"scheme\":\"rk4\"}\n").unwrap();
    let out = ibrod(
        dir.path(),
        &["stability", "--rescore", map.to_str().unwrap()],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--rescore") && err.contains("line 1"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

/// `ibrod inspect` describes a recorded state with the function the run
/// summary uses: the same class, contact sites and helix fit for the last
/// frame of a closed twisted ring (whose periodic contact rule matters: read
/// as an open rod its two ends would touch).
#[test]
fn inspect_reports_the_shape_the_run_summary_gives() {
    let dir = common::tempdir();
    ibrod_ok(
        dir.path(),
        &[
            "run",
            "twisted-ring",
            "--set",
            "fluid.grid=32",
            "--set",
            "kernel.width=0.3125",
            "--steps",
            "4",
            "--quiet",
            "--out",
            "r.mcap",
            "--summary-json",
            "s.json",
        ],
    );
    let read = |name: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(dir.path().join(name)).expect(name)).expect(name)
    };
    let summary = read("s.json");
    let out = ibrod_ok(dir.path(), &["inspect", "r.mcap", "--json"]);
    let inspected: serde_json::Value = serde_json::from_slice(&out.stdout).expect("inspect json");
    let last = &inspected["last_frame"];
    assert_eq!(last["step"], 4);
    let shape = &last["shape"];
    assert_eq!(shape["shape"], summary["shape"]);
    assert_eq!(shape["shape"], "ring");
    assert_eq!(shape["contact_sites"], summary["contact_sites"]);
    assert_eq!(shape["helix"], summary["helix"]);
    // The text form says the same.
    let out = ibrod(
        dir.path(),
        &["inspect", "r.mcap", "--step", "4", "--point", "0"],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("shape: ring (0 contact sites), mean curvature"),
        "{text}"
    );
}

#[test]
fn bench_times_the_loop_scenes_own_scheme_unless_told() {
    let dir = common::tempdir();
    let schemes = |args: &[&str]| -> Vec<String> {
        let mut all = vec![
            "bench",
            "--grid",
            "16",
            "--steps",
            "2",
            "--no-recording",
            "--json",
        ];
        all.extend_from_slice(args);
        let out = ibrod_ok(dir.path(), &all);
        let rows: serde_json::Value = serde_json::from_slice(&out.stdout).expect("bench JSON");
        let rows = rows
            .as_array()
            .expect("one row per scheme and thread count");
        rows.iter()
            .map(|r| r["scheme"].as_str().expect("scheme").to_string())
            .collect()
    };
    // The loop scene runs midpoint at dt = 0.02 s: what a plain bench times.
    assert_eq!(schemes(&[]), ["midpoint"]);
    assert_eq!(
        schemes(&["--schemes", "euler,midpoint"]),
        ["euler", "midpoint"]
    );
}

#[test]
fn bench_names_the_vector_kernels_it_ran() {
    let dir = common::tempdir();
    let args = ["bench", "--grid", "16", "--steps", "2", "--no-recording"];
    let expected =
        ibrod::study::bench::vector_kernels_name(ibrod::fluid::VectorKernels::detected());
    #[cfg(target_arch = "x86_64")]
    assert_eq!(
        expected == "avx512f",
        std::arch::is_x86_feature_detected!("avx512f"),
        "{expected}"
    );
    let mut json = args.to_vec();
    json.push("--json");
    let out = ibrod_ok(dir.path(), &json);
    let rows: serde_json::Value = serde_json::from_slice(&out.stdout).expect("bench JSON");
    for row in rows.as_array().expect("rows") {
        assert_eq!(row["vector_kernels"], expected, "{row}");
    }
    let text = String::from_utf8_lossy(&ibrod_ok(dir.path(), &args).stdout).to_string();
    assert!(
        text.contains(&format!("vector kernels {expected}")),
        "{text}"
    );
}

#[test]
fn a_missing_argument_is_named_on_the_one_line() {
    bad(&["render"], &["required", "<FILES>"]);
    bad(&["sweep", "merge", "a.jsonl"], &["required", "--out"]);
}

/// Each renamed flag: the new name is in the help, the old spelling is
/// not, and the old spelling still parses to the same command line.
#[test]
fn renamed_flags_keep_their_old_spelling_as_a_hidden_alias() {
    let dir = common::tempdir();
    let ibrod = |env: bool, args: &[&str]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_ibrod"));
        c.current_dir(dir.path()).args(args);
        if env {
            c.env("IBROD_PARSE_ONLY", "1");
        }
        c.output().expect("spawn ibrod")
    };
    for (command, new, old, value) in [
        ("render", "--out", "--output", "a.png"),
        ("plot", "--out", "--output", "a.png"),
        ("export", "--out", "--output", "a.csv"),
        ("sweep", "--threads", "--jobs", "2"),
        ("converge", "--time-steps", "--steps", "0.01,0.005"),
        ("converge", "--until", "--time", "1"),
        ("bench", "--timed-steps", "--steps", "5"),
        ("stability", "--probe-steps", "--steps", "5"),
        ("plot", "--log-y", "--log", ""),
        ("critical-twist", "", "--scene", "straight"),
    ] {
        let help = String::from_utf8_lossy(&ibrod(false, &[command, "--help"]).stdout).to_string();
        let flags: Vec<&str> = help
            .split(|c: char| c.is_whitespace() || c == ',' || c == '=')
            .filter(|w| w.starts_with("--"))
            .collect();
        assert!(!flags.contains(&old), "{command}: {old} in the help");
        if !new.is_empty() {
            assert!(flags.contains(&new), "{command}: {new} not in the help");
        }
        let mut base: Vec<&str> = vec![command];
        if ["render", "plot", "export"].contains(&command) {
            base.push("a.mcap");
        }
        for flag in [old, new].into_iter().filter(|f| !f.is_empty()) {
            let mut args = base.clone();
            args.push(flag);
            if !value.is_empty() {
                args.push(value);
            }
            if flag == "--log-y" || flag == "--log" {
                args.extend(["-o", "a.png"]);
            }
            let out = ibrod(true, &args);
            assert!(
                out.status.success(),
                "{args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
    // The positional scene of critical-twist.
    assert!(ibrod(true, &["critical-twist", "straight"])
        .status
        .success());
}

#[test]
fn the_parse_only_switch_checks_the_command_line_and_runs_nothing() {
    let dir = common::tempdir();
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_ibrod"))
            .current_dir(dir.path())
            .env("IBROD_PARSE_ONLY", "1")
            .args(args)
            .output()
            .expect("spawn ibrod")
    };
    let ok = run(&["run", "loop", "--steps", "3", "--out", "a.mcap"]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(ok.stdout.is_empty() && ok.stderr.is_empty());
    assert!(
        !dir.path().join("a.mcap").exists() && !dir.path().join("recordings").exists(),
        "a parse-only run wrote files"
    );
    let refused = run(&["run", "loop", "--stesp", "3"]);
    assert_eq!(refused.status.code(), Some(2));
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains("--stesp") && err.trim().lines().count() == 1,
        "{err}"
    );
    // A value clap cannot parse is refused too.
    assert_eq!(run(&["run", "--until", "soon"]).status.code(), Some(2));
}

/// A full disk, as `/dev/full` plays it (every write refused with ENOSPC,
/// no root needed): the run exits 1 saying so in words and naming the file;
/// with a checkpoint written before the failure, it prints the command that
/// continues the run.
#[test]
fn a_full_disk_is_said_in_words_naming_the_file_and_how_to_continue() {
    if !std::path::Path::new("/dev/full").exists() {
        return;
    }
    let dir = common::tempdir();
    let d = dir.path();
    let run = |args: &[&str]| {
        let mut all = vec!["run", "loop", "--quiet"];
        all.extend(args);
        all.extend(common::SMALL);
        ibrod(d, &all)
    };
    for name in ["x.mcap", "x.rrd"] {
        std::os::unix::fs::symlink("/dev/full", d.join(name)).expect("symlink");
        let out = run(&["--steps", "5", "--out", name]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {err}");
        let format = if name.ends_with("mcap") {
            "mcap"
        } else {
            "rerun"
        };
        assert_eq!(
            err.lines().next(),
            Some(format!("ibrod: {format} recording {name}: no space left on device").as_str()),
            "{err}"
        );
        assert!(!err.contains("continue with"), "no checkpoint: {err}");
    }
    ibrod_ok(
        d,
        &[
            "run",
            "loop",
            "--quiet",
            "--steps",
            "5",
            "--checkpoint",
            "c.ckpt",
            "--out",
            "a.mcap",
            "--set",
            "fluid.grid=16",
            "--set",
            "kernel.width=0.625",
            "--set",
            "rod.points=24",
        ],
    );
    let out = ibrod(
        d,
        &[
            "run", "--resume", "c.ckpt", "--steps", "10", "--out", "x.mcap", "--out", "b.mcap",
            "--quiet",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    // Each recording read back: the one on the full disk holds nothing,
    // the one after it was never begun; one begun before the failure was
    // finished where the run stopped.
    assert!(
        err.contains("ibrod: x.mcap holds nothing readable (not a regular file)"),
        "{err}"
    );
    assert!(
        err.contains("ibrod: b.mcap was not written: the run stopped before it began"),
        "{err}"
    );
    let out = ibrod(
        d,
        &[
            "run", "--resume", "c.ckpt", "--steps", "10", "--out", "b.mcap", "--out", "x.mcap",
            "--quiet",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("ibrod: b.mcap is complete (finished where the run stopped)")
            || err.contains("ibrod: b.mcap is complete and empty"),
        "{err}"
    );
    assert!(!err.contains("b.mcap is truncated"), "{err}");
    assert!(
        err.contains("mcap recording x.mcap: no space left on device"),
        "{err}"
    );
    assert!(
        err.contains(
            "checkpoint c.ckpt at step 5 (t = 0.1000 s); continue with: ibrod run --resume c.ckpt"
        ),
        "{err}"
    );
}

/// Every numeric flag of every command refuses what is no value of it
/// (`nan`, `inf`, `1e309`, zero or a negative number where it takes none),
/// in one line naming the flag and the value, and in the same words
/// whether the value is given as `--x=v` or `--x v`.
#[test]
fn every_numeric_flag_refuses_the_same_way_in_both_forms() {
    let cases: &[(&[&str], &str, &[&str])] = &[
        (&["run"], "--until", &["nan", "inf", "0", "-1", "1e309"]),
        (&["run"], "--steps", &["0", "-4", "1.5", "1e309"]),
        (&["run"], "--threads", &["0", "-1"]),
        (
            &["run", "--checkpoint", "c.ckpt"],
            "--checkpoint-every",
            &["nan", "0", "-5", "inf"],
        ),
        (
            &["sweep", "loop", "--vary", "rod.twist=1pi"],
            "--until",
            &["nan", "-1", "0"],
        ),
        (
            &["sweep", "loop", "--vary", "rod.twist=1pi"],
            "--threads",
            &["0", "-2"],
        ),
        (
            &["sweep", "loop", "--vary", "rod.twist=1pi"],
            "--checkpoint-every",
            &["0", "nan"],
        ),
        (&["converge"], "--until", &["nan", "0", "-1", "inf"]),
        (&["converge"], "--grids", &["0", "-32", "32,nan"]),
        (
            &["converge"],
            "--time-steps",
            &["0.01,nan", "-0.01,0.005", "0,0"],
        ),
        (&["converge"], "--blobs", &["0.4,-0.2", "inf,0.1"]),
        (&["converge"], "--kernel-cells", &["0", "-1"]),
        (&["validate"], "--threads", &["0", "-1"]),
        (&["inspect", "a.mcap"], "--time", &["nan", "-1", "inf"]),
        (&["inspect", "a.mcap"], "--step", &["-1", "1.5"]),
        (&["inspect", "a.mcap"], "--point", &["-2", "nan"]),
        (&["inspect", "a.mcap"], "--motion", &["0", "-3"]),
        (
            &["render", "a.mcap", "-o", "x.png"],
            "--time",
            &["nan", "-1"],
        ),
        (
            &["render", "a.mcap", "-o", "x.png"],
            "--fps",
            &["nan", "0", "-1", "inf"],
        ),
        (
            &["render", "a.mcap", "-o", "x.png"],
            "--every",
            &["0", "-1"],
        ),
        (
            &["render", "a.mcap", "-o", "x.png"],
            "--azimuth",
            &["nan", "inf"],
        ),
        (
            &["render", "a.mcap", "-o", "x.png"],
            "--elevation",
            &["nan", "-inf"],
        ),
        (&["stability"], "--viscosities", &["0.01,nan", "-1", "0"]),
        (&["stability"], "--moduli", &["0", "inf"]),
        (&["stability"], "--grids", &["0", "-32"]),
        (&["stability"], "--probe-steps", &["0", "-1"]),
        (&["stability"], "--iterations", &["-1", "1000"]),
        (
            &["calibrate"],
            "--viscosity",
            &["nan", "0", "-100", "1e309"],
        ),
        (&["calibrate"], "--boxes", &["10,nan", "-10", "1e6"]),
        (&["calibrate"], "--mesh-width", &["0", "nan", "-0.1"]),
        (&["calibrate"], "--points", &["0", "-3", "1000000"]),
        (&["bench"], "--grid", &["0", "-64"]),
        (&["bench", "--fft-only"], "--grid", &["100000"]),
        (&["bench"], "--threads", &["0", "1,-1"]),
        (&["bench"], "--timed-steps", &["0", "-1"]),
        (&["critical-twist"], "--kappa", &["nan", "-inf", "0,1e309"]),
        (&["critical-twist"], "--viscosity", &["0", "-1", "0.01,nan"]),
        (&["critical-twist"], "--until", &["nan", "0", "-1", "inf"]),
        (&["critical-twist"], "--threads", &["0"]),
        (&["critical-twist"], "--departure", &["nan", "-0.1"]),
    ];
    let dir = common::tempdir();
    for (prefix, flag, values) in cases {
        for v in *values {
            let mut spaced: Vec<&str> = prefix.to_vec();
            spaced.extend([*flag, v]);
            let joined_arg = format!("{flag}={v}");
            let mut joined: Vec<&str> = prefix.to_vec();
            joined.push(&joined_arg);
            let mut lines = Vec::new();
            for args in [&spaced, &joined] {
                let out = ibrod(dir.path(), args);
                let err = String::from_utf8_lossy(&out.stderr).to_string();
                assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
                assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
                assert!(!err.contains("panicked"), "{args:?}: {err}");
                assert!(err.contains(flag), "{args:?} does not name {flag}: {err}");
                lines.push(err);
            }
            assert_eq!(
                lines[0], lines[1],
                "{prefix:?} {flag} {v}: the two forms differ"
            );
        }
    }
}

/// No two outputs of one command are one file, however spelled; a merge
/// writes none of its shards; a picture is written in the format its name
/// says or refused.
#[test]
fn outputs_that_are_one_file_or_of_another_format_are_refused_before_any_work() {
    let run = ["run", "loop", "--steps", "1"];
    for (extra, must) in [
        (
            vec!["--out", "a.mcap", "--summary-json", "a.mcap"],
            "--summary-json a.mcap: is also --out",
        ),
        (
            vec!["--out", "a.mcap", "--checkpoint", "./a.mcap"],
            "--checkpoint ./a.mcap: is also --out a.mcap",
        ),
        (
            vec!["--out", "a.rrd", "--out", "a.rrd"],
            "--out a.rrd: is also --out",
        ),
        (
            vec!["--checkpoint", "c.ckpt", "--summary-json", "c.ckpt"],
            "--summary-json c.ckpt: is also --checkpoint",
        ),
    ] {
        let mut args = run.to_vec();
        args.extend(extra);
        bad(&args, &[must, "give each output its own file"]);
    }
    bad(
        &[
            "sweep",
            "loop",
            "--vary",
            "rod.twist=1pi",
            "--out",
            "r.jsonl",
            "--csv",
            "r.jsonl",
        ],
        &["--csv r.jsonl: is also --out"],
    );
    bad(
        &["render", "a.mcap", "-o", "x.jpg"],
        &["-o x.jpg: a .jpg file name; ibrod writes this output as .png only"],
    );
    bad(
        &["render", "a.mcap", "-o", "x.mp4"],
        &["-o x.mp4", ".png only"],
    );
    bad(
        &["render", "a.mcap", "--gif", "x.png"],
        &["--gif x.png", ".gif only"],
    );
    bad(
        &["render", "a.mcap", "-o", "x.png", "--gif", "x.png"],
        &["--gif x.png"],
    );
    bad(
        &["plot", "a.mcap", "-o", "x.svg"],
        &["-o x.svg", ".png only"],
    );
    bad(
        &[
            "plot-sweep",
            "r.jsonl",
            "--x",
            "a",
            "--y",
            "b",
            "-o",
            "x.pdf",
        ],
        &["-o x.pdf", ".png only"],
    );
    bad(
        &["converge", "--plot", "wp.jpeg"],
        &["--plot wp.jpeg", ".png only"],
    );
    bad(
        &["run", "loop", "--steps", "1", "--summary-json", "s.txt"],
        &["--summary-json s.txt", ".json only"],
    );
    bad(
        &[
            "sweep",
            "loop",
            "--vary",
            "rod.twist=1pi",
            "--csv",
            "r.xlsx",
        ],
        &["--csv r.xlsx", ".csv only"],
    );
    bad(
        &["sweep", "loop", "--vary", "rod.twist=1pi", "--out", "r.csv"],
        &["--out r.csv", ".jsonl only"],
    );
    // Nothing is written over the scene file the command reads.
    let scenes = common::tempdir();
    let scene = "[rod]\ntwist = \"4pi\"\n";
    for (file, args) in [
        (
            "s.json",
            &["run", "s.json", "--steps", "1", "--summary-json", "s.json"][..],
        ),
        (
            "s.csv",
            &[
                "sweep",
                "s.csv",
                "--vary",
                "rod.twist=1pi",
                "--csv",
                "s.csv",
            ],
        ),
    ] {
        std::fs::write(scenes.path().join(file), scene).unwrap();
        let out = ibrod(scenes.path(), args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(&format!("{file}: is also the scene file ({file})"))
                || err.contains(&format!("{file}: is also a file the run reads ({file})")),
            "{args:?}: {err}"
        );
        assert_eq!(
            std::fs::read_to_string(scenes.path().join(file)).unwrap(),
            scene
        );
    }
    // Nothing was written by any of them.
    let dir = common::tempdir();
    let out = ibrod(
        dir.path(),
        &[
            "run",
            "loop",
            "--steps",
            "1",
            "--out",
            "a.mcap",
            "--summary-json",
            "a.mcap",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "nothing written"
    );
}

/// A file another ibrod is writing is refused, naming the process, and is
/// free again once that process ends, however it ends.
#[test]
fn a_second_writer_of_a_file_is_refused_while_the_first_writes() {
    let dir = common::tempdir();
    let d = dir.path();
    let mut first = Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(d)
        .args([
            "run",
            "loop",
            "--until",
            "1000",
            "--quiet",
            "--out",
            "shared.mcap",
        ])
        .args(common::SMALL)
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    let lock = d.join(".shared.mcap.ibrod-lock");
    let start = std::time::Instant::now();
    while !lock.exists() && start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    for args in [
        &[
            "run",
            "loop",
            "--steps",
            "2",
            "--quiet",
            "--out",
            "shared.mcap",
        ][..],
        &[
            "run",
            "loop",
            "--steps",
            "2",
            "--quiet",
            "--out",
            "./shared.mcap",
        ],
    ] {
        let mut all = args.to_vec();
        all.extend(common::SMALL);
        let out = ibrod(d, &all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains(&format!(
                "another ibrod (process {}) is writing it",
                first.id()
            )),
            "{err}"
        );
    }
    // SIGKILL: the lock goes with the process; the file is free.
    first.kill().expect("kill");
    first.wait().expect("wait");
    let mut all = vec![
        "run",
        "loop",
        "--steps",
        "2",
        "--quiet",
        "--out",
        "shared.mcap",
    ];
    all.extend(common::SMALL);
    ibrod_ok(d, &all);
    assert!(!lock.exists(), "the lock file is removed when the run ends");
}

/// A run replaces a recording that is there, and says so.
#[test]
fn a_replaced_recording_is_said_in_the_summary() {
    let dir = common::tempdir();
    let d = dir.path();
    let mut args = vec![
        "run",
        "straight",
        "--steps",
        "2",
        "--out",
        "r.mcap",
        "--summary-json",
        "s.json",
    ];
    args.extend(common::SMALL);
    let first = ibrod_ok(d, &args);
    assert!(!String::from_utf8_lossy(&first.stdout).contains("replacing"));
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("s.json")).unwrap()).unwrap();
    assert_eq!(s["files"][0].get("replaced"), None);
    let again = ibrod_ok(d, &args);
    let text = String::from_utf8_lossy(&again.stdout);
    assert!(
        text.lines().any(|l| l.starts_with("wrote        r.mcap")
            && l.contains("replacing the file that was there")),
        "{text}"
    );
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("s.json")).unwrap()).unwrap();
    assert_eq!(s["files"][0]["replaced"], true);
}

/// No silent fallback: a time outside the recording, a step longer than
/// the run, a file that is no recording named as itself.
#[test]
fn what_a_recording_or_a_scene_cannot_answer_is_refused_not_guessed() {
    let dir = common::tempdir();
    let d = dir.path();
    let mut args = vec![
        "run", "straight", "--until", "0.2", "--quiet", "--out", "r.mcap", "--out", "r.rrd",
    ];
    args.extend(common::SMALL);
    ibrod_ok(d, &args);
    for file in ["r.mcap", "r.rrd"] {
        let out = ibrod(d, &["inspect", file, "--time", "99"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains(
                "--time 99: outside the recording: its geometry frames span t = 0.0000 to 0.2000 s"
            ),
            "{err}"
        );
        let out = ibrod(d, &["render", file, "--time", "99", "-o", "x.png"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains("--time 99: outside the recording"), "{err}");
        assert!(!d.join("x.png").exists());
        // Within the frames (the last one at 0.2 s) it answers.
        ibrod_ok(d, &["inspect", file, "--time", "0.2"]);
    }
    std::fs::write(d.join("notes.txt"), "notes").unwrap();
    let out = ibrod(d, &["plot", "--runs", "notes.txt", "-o", "p.png"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("notes.txt: not a recording") && !err.contains("--out"),
        "{err}"
    );
    bad(
        &[
            "run",
            "straight",
            "--set",
            "time.step=10",
            "--set",
            "time.end=6",
        ],
        &["time.step = 10: is longer than the run (time.end = 6 s)"],
    );
    bad(
        &["run", "straight", "--until", "0.01"],
        &["--until 0.01: is shorter than one step (time.step = 0.02 s)"],
    );
}

/// A reader that stops reading (`| head`) ends the command quietly.
#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    let dir = common::tempdir();
    let d = dir.path();
    // More than a pipe holds (64 KiB): a frame every step, a line each.
    let mut args = vec![
        "run",
        "straight",
        "--until",
        "20",
        "--quiet",
        "--out",
        "r.mcap",
        "--set",
        "record.every=1",
    ];
    args.extend(common::SMALL);
    ibrod_ok(d, &args);
    let mut child = Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(d)
        .args(["inspect", "r.mcap", "--point", "3"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    // Read one line, then close the pipe, as `head -1` does.
    {
        use std::io::BufRead;
        let stdout = child.stdout.take().expect("stdout");
        let mut line = String::new();
        std::io::BufReader::new(stdout)
            .read_line(&mut line)
            .unwrap();
        assert!(!line.is_empty());
    }
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(141), "{err}");
    assert!(err.trim().is_empty(), "quietly: {err}");
}
