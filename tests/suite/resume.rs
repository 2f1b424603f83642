//! Checkpoints and resume: a run of N steps
//! resumed for K equals, bit for bit, a run of N + K steps; SIGKILL after a
//! checkpoint and SIGTERM both resume to the same final state; bad
//! checkpoint files are refused in one line with exit code 2; a study's
//! results are reused only when made with the same settings.

use crate::common;

use ibrod::checkpoint;
use ibrod::model::ModelState;
use ibrod::playback::{read_pieces, read_recording};
use ibrod::run::{run_key, run_resumable, run_scene, RunOptions};
use ibrod::scene::{Scene, ValidScene};
use ibrod::simulation::{CheckpointPlan, RunSummary};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The loop preset on a 16³ grid (c = h = 0.625 cm, 24 points): cheap, and
/// with a fast transient so that every step changes every number.
fn small(sets: &[&str]) -> ValidScene {
    let mut s = Scene::load("loop").expect("preset");
    for a in [
        "fluid.grid=16",
        "kernel.width=0.625",
        "rod.points=24",
        "record.every=7",
    ]
    .iter()
    .chain(sets)
    {
        s.set(a).unwrap_or_else(|e| panic!("{a}: {e}"));
    }
    s.validate().expect("valid")
}

fn state_bits(s: &ModelState) -> Vec<u64> {
    let mut v = vec![s.time.to_bits(), s.steps, s.end_work.to_bits()];
    for x in s.positions.iter().chain(&s.velocity).chain(&s.spin) {
        v.extend([x.x.to_bits(), x.y.to_bits(), x.z.to_bits()]);
    }
    for d in &s.triads {
        v.extend(d.to_cols_array().iter().map(|x| x.to_bits()));
    }
    for c in &s.fluid {
        v.extend(c.iter().map(|x| x.to_bits()));
    }
    if let Some((dt, h)) = &s.advection_history {
        v.push(dt.to_bits());
        for c in h {
            v.extend(c.iter().map(|x| x.to_bits()));
        }
    }
    v
}

fn summary_bits(s: &RunSummary) -> Vec<u64> {
    let e = &s.energies;
    vec![
        s.steps,
        s.time.to_bits(),
        e.elastic.bend.to_bits(),
        e.elastic.twist.to_bits(),
        e.kinetic.map(f64::to_bits).unwrap_or(0),
        s.peak_speed.to_bits(),
        s.peak_bend.0.to_bits(),
        s.peak_bend.1.to_bits(),
        s.dt_range.0.to_bits(),
        s.dt_range.1.to_bits(),
        s.extreme_writhe.map(f64::to_bits).unwrap_or(0),
        s.diagnostics.twist.to_bits(),
    ]
}

/// Runs `scene` for `n` steps with a checkpoint, then resumes it to `total`
/// steps, and runs it unbroken to `total`; returns both final states and
/// summaries.
fn split_and_whole(scene: &ValidScene, n: u64, total: u64) -> [(Vec<u64>, Vec<u64>); 2] {
    let dir = common::tempdir();
    let ck = dir.path().join("run.ckpt");
    let first = RunOptions {
        steps: Some(n),
        checkpoint: Some(CheckpointPlan {
            path: ck.clone(),
            schedule: ibrod::simulation::Schedule::Never,
            outputs: Vec::new(),
            summary_json: None,
        }),
        ..Default::default()
    };
    run_scene(scene, &first, None).expect("first part");
    let c = checkpoint::read(&ck).expect("checkpoint readable");
    assert_eq!(c.header.steps, n);
    let resumed_scene = ibrod::run::resumed_scene(&c, &ck).expect("scene");
    // Restoring gives back exactly the stored state (every field a step reads).
    let mut m = ibrod::model::Model::new(resumed_scene.model);
    assert!(m.restore(&c.state));
    assert!(
        state_bits(&m.state()) == state_bits(&c.state),
        "restore loses state"
    );
    let end = dir.path().join("end-resumed.ckpt");
    let second = RunOptions {
        steps: Some(total),
        resume: Some(c),
        checkpoint: Some(CheckpointPlan {
            path: end.clone(),
            schedule: ibrod::simulation::Schedule::Never,
            outputs: Vec::new(),
            summary_json: None,
        }),
        ..Default::default()
    };
    let (s2, _) = run_scene(&resumed_scene, &second, None).expect("resumed part");
    assert_eq!(s2.resumed_from.map(|r| r.0), Some(n));
    let whole_end = dir.path().join("end-whole.ckpt");
    let whole = RunOptions {
        steps: Some(total),
        checkpoint: Some(CheckpointPlan {
            path: whole_end.clone(),
            schedule: ibrod::simulation::Schedule::Never,
            outputs: Vec::new(),
            summary_json: None,
        }),
        ..Default::default()
    };
    let (s1, _) = run_scene(scene, &whole, None).expect("whole run");
    let a = checkpoint::read(&end).expect("end checkpoint").state;
    let b = checkpoint::read(&whole_end).expect("end checkpoint").state;
    [
        (state_bits(&a), summary_bits(&s2)),
        (state_bits(&b), summary_bits(&s1)),
    ]
}

/// A rod clamped at its start, driven and turned at its end under a ramped
/// force and torque, with a body force and the strands' repulsion.
const LOADED: [&str; 8] = [
    "ends.start.kind=clamped",
    "ends.end.kind=driven",
    "ends.end.speed=[0.0, 0.0, 0.2]",
    "ends.end.turns=1.0",
    "ends.end.turn_time=0.05",
    "ends.end.force=[0.1, 0.0, 0.5]",
    "ends.end.ramp=0.05",
    "ends.contact_diameter=0.3",
];

#[test]
fn a_resumed_run_is_bit_identical_to_one_that_never_stopped() {
    for sets in [
        &["time.scheme=euler"][..],
        &["time.scheme=midpoint"][..],
        // The Adams-Bashforth advection reads the previous step's.
        &["time.scheme=trapezoidal"][..],
        &["time.scheme=trapezoidal", "fluid.advection=off"][..],
        // The automatic step reads the point velocities of the last step.
        &["time.step=auto"][..],
        // The creeping-flow engine has no fluid state to store.
        &["fluid.model=stokes", "time.scheme=euler", "time.step=auto"][..],
        &[
            "fluid.model=stokes",
            "time.scheme=midpoint",
            "time.step=auto",
        ][..],
        &["time.step=auto", "time.scheme=trapezoidal"][..],
        // Held, pulled, turned and weighed, strands repelling: the loads
        // depend on time and the work done so far is state.
        &LOADED[..],
        &[
            LOADED[0],
            LOADED[1],
            LOADED[2],
            LOADED[3],
            LOADED[4],
            LOADED[5],
            LOADED[6],
            LOADED[7],
            "fluid.model=stokes",
            "time.scheme=euler",
            "time.step=auto",
        ][..],
    ] {
        let scene = small(sets);
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let [resumed, whole] = pool.install(|| split_and_whole(&scene, 13, 30));
            assert!(
                resumed.0 == whole.0,
                "{sets:?}, {threads} threads: the resumed state differs"
            );
            assert_eq!(
                resumed.1, whole.1,
                "{sets:?}, {threads} threads: the resumed summary differs"
            );
        }
    }
}

use common::{ibrod, ibrod_ok};

/// [`common::SMALL`] with a geometry frame every 7 steps.
const SMALL: [&str; 8] = {
    let s = common::SMALL;
    [
        s[0],
        s[1],
        s[2],
        s[3],
        s[4],
        s[5],
        "--set",
        "record.every=7",
    ]
};

fn with_small<'a>(args: &[&'a str]) -> Vec<&'a str> {
    let mut v = args.to_vec();
    v.extend(SMALL);
    v
}

fn wait_for(path: &Path, limit: Duration) {
    let start = Instant::now();
    while !path.exists() {
        assert!(start.elapsed() < limit, "{} never appeared", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Two final checkpoints hold the same run: the same payload bytes (fluid,
/// points, triads, velocities) and the same header (clock, step count,
/// accumulated figures, scene) but for the run's plan, whose recordings differ.
fn assert_same_run(a: &[u8], b: &[u8]) {
    let header_end = |b: &[u8]| 20 + u64::from_le_bytes(b[12..20].try_into().unwrap()) as usize;
    assert!(
        a[header_end(a)..a.len() - 4] == b[header_end(b)..b.len() - 4],
        "state after resume differs from the unbroken run's"
    );
    let header = |b: &[u8]| {
        let mut h = checkpoint::decode(b, Path::new("x.ckpt")).unwrap().header;
        h.plan = None;
        h
    };
    assert_eq!(
        header(a),
        header(b),
        "clock, step count or accumulated figures differ"
    );
}

/// Runs `loop` (small) unbroken to `until` with a final checkpoint `name`.
fn unbroken(dir: &Path, until: &str, name: &str) -> Vec<u8> {
    ibrod_ok(
        dir,
        &with_small(&[
            "run",
            "loop",
            "--quiet",
            "--until",
            until,
            "--checkpoint",
            name,
        ]),
    );
    std::fs::read(dir.join(name)).expect("final checkpoint")
}

/// Starts `loop` (small) towards t = 1000 s, checkpointing to `ckpt` every
/// 0.05 s of wall time and recording to `out`: a run to stop from outside.
fn long_run(d: &Path, ckpt: &str, out: &str, stderr: Stdio) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(d)
        .args(with_small(&[
            "run",
            "loop",
            "--quiet",
            "--until",
            "1000",
            "--checkpoint",
            ckpt,
            "--checkpoint-every",
            "0.05",
            "--out",
            out,
        ]))
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .expect("spawn")
}

#[test]
fn a_run_killed_after_its_first_checkpoint_resumes_to_the_same_final_state() {
    let dir = common::tempdir();
    let d = dir.path();
    let reference = unbroken(d, "30", "whole.ckpt");
    // A long run checkpointing often, killed with SIGKILL once it has one.
    let mut child = long_run(d, "killed.ckpt", "killed.mcap", Stdio::null());
    wait_for(&d.join("killed.ckpt"), Duration::from_secs(120));
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    let c = checkpoint::read(&d.join("killed.ckpt")).expect("the checkpoint survives SIGKILL");
    assert!(c.header.steps > 0);
    assert!(c.header.steps < 3000, "killed after the reference's end");
    // Resume to t = 30 s; its final checkpoint must equal the unbroken run's.
    ibrod_ok(
        d,
        &["run", "--resume", "killed.ckpt", "--until", "30", "--quiet"],
    );
    let resumed = std::fs::read(d.join("killed.ckpt")).expect("final checkpoint");
    assert_same_run(&resumed, &reference);
}

#[cfg(unix)]
#[test]
fn sigterm_finishes_the_step_checkpoints_and_exits_130_and_the_pieces_read_as_one_run() {
    let dir = common::tempdir();
    let d = dir.path();
    let reference = unbroken(d, "30", "whole.ckpt");
    let child = long_run(d, "run.ckpt", "run.mcap", Stdio::piped());
    // Once it has checkpointed it is stepping; then ask it to stop.
    wait_for(&d.join("run.ckpt"), Duration::from_secs(120));
    let pid = child.id().to_string();
    let killed = Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill");
    assert!(killed.success());
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("ibrod run --resume run.ckpt"), "{err}");
    let c = checkpoint::read(&d.join("run.ckpt")).expect("checkpoint");
    let stopped_at = c.header.steps;
    // The run stops soon after its first checkpoint, far before t = 30 s.
    assert!(
        stopped_at < 3000,
        "stopped at step {stopped_at}, after the reference's end"
    );
    // The recording was finished with the last frame and says why it stopped.
    let rec = read_recording(&d.join("run.mcap")).expect("readable");
    assert!(!rec.truncated);
    assert_eq!(rec.step_range().map(|r| r.1), Some(stopped_at));
    assert!(
        rec.run_error.as_deref().unwrap_or("").contains("SIGTERM"),
        "{:?}",
        rec.run_error
    );
    // Resume to t = 30 s into a second piece.
    ibrod_ok(
        d,
        &[
            "run",
            "--resume",
            "run.ckpt",
            "--until",
            "30",
            "--quiet",
            "--out",
            "rest.mcap",
        ],
    );
    let resumed = std::fs::read(d.join("run.ckpt")).expect("final checkpoint");
    assert_same_run(&resumed, &reference);
    // The two pieces read as one timeline equal to an unbroken recording.
    let out = ibrod(
        d,
        &with_small(&[
            "run",
            "loop",
            "--quiet",
            "--until",
            "30",
            "--out",
            "whole.mcap",
        ]),
    );
    assert!(out.status.success());
    let pieces: Vec<PathBuf> = vec![d.join("rest.mcap"), d.join("run.mcap")];
    let joined = read_pieces(&pieces).expect("pieces");
    let whole = read_recording(&d.join("whole.mcap")).expect("whole");
    assert_eq!(joined.scalars.len(), whole.scalars.len());
    for (a, b) in joined.scalars.iter().zip(&whole.scalars) {
        assert_eq!(a.step, b.step);
        assert_eq!(a.energies(), b.energies(), "step {}", a.step);
        assert!(a.energies().is_some());
    }
    let steps =
        |r: &ibrod::playback::Recording| r.geometry.iter().map(|g| g.step).collect::<Vec<_>>();
    // The unbroken recording has frames every 7 steps; the pieces have those
    // and the last frame of the first piece.
    for s in steps(&whole) {
        assert!(steps(&joined).contains(&s), "frame {s} missing");
    }
    ibrod_ok(d, &["inspect", "run.mcap", "rest.mcap"]);
}

fn one_line_exit_2(out: &Output, must: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    for m in must {
        assert!(err.contains(m), "{err} lacks {m}");
    }
}

#[test]
fn bad_checkpoints_and_flags_are_refused_in_one_line() {
    let dir = common::tempdir();
    let d = dir.path();
    let good = unbroken(d, "0.1", "good.ckpt");
    std::fs::write(d.join("short.ckpt"), &good[..good.len() / 2]).unwrap();
    std::fs::write(d.join("foreign.ckpt"), b"PK\x03\x04 not a checkpoint").unwrap();
    let mut flipped = good.clone();
    let k = flipped.len() - 100;
    flipped[k] ^= 0x40;
    std::fs::write(d.join("flipped.ckpt"), &flipped).unwrap();
    one_line_exit_2(
        &ibrod(d, &["run", "--resume", "short.ckpt"]),
        &["--resume", "short.ckpt", "truncated"],
    );
    one_line_exit_2(
        &ibrod(d, &["run", "--resume", "foreign.ckpt"]),
        &["--resume", "not an ibrod checkpoint"],
    );
    one_line_exit_2(
        &ibrod(d, &["run", "--resume", "flipped.ckpt"]),
        &["checksum"],
    );
    one_line_exit_2(
        &ibrod(d, &["run", "--resume", "missing.ckpt"]),
        &["--resume", "missing.ckpt"],
    );
    one_line_exit_2(
        &ibrod(d, &["run", "loop", "--resume", "good.ckpt"]),
        &["--resume"],
    );
    // A directory that cannot be made (a file is in the way).
    std::fs::write(d.join("a-file"), b"x").unwrap();
    one_line_exit_2(
        &ibrod(d, &["run", "--checkpoint", "a-file/x.ckpt", "--steps", "1"]),
        &["--checkpoint", "a-file/x.ckpt"],
    );
    one_line_exit_2(
        &ibrod(d, &["run", "--checkpoint-every", "10", "--steps", "1"]),
        &["--checkpoint-every", "--checkpoint FILE"],
    );
    one_line_exit_2(
        &ibrod(
            d,
            &["run", "--checkpoint", "x.ckpt", "--checkpoint-every", "-1"],
        ),
        &["--checkpoint-every -1"],
    );
    // The good one still resumes (and nothing above replaced it).
    assert_eq!(std::fs::read(d.join("good.ckpt")).unwrap(), good);
}

#[test]
fn a_trapezoidal_checkpoint_without_its_advection_history_is_refused_in_one_line() {
    let dir = common::tempdir();
    let d = dir.path();
    let args = with_small(&[
        "run",
        "loop",
        "--quiet",
        "--steps",
        "5",
        "--set",
        "time.scheme=trapezoidal",
        "--checkpoint",
        "t.ckpt",
    ]);
    ibrod_ok(d, &args);
    let mut c = checkpoint::read(&d.join("t.ckpt")).expect("checkpoint");
    assert!(c.state.advection_history.is_some(), "the history is stored");
    c.state.advection_history = None;
    checkpoint::write(&d.join("bare.ckpt"), &c).expect("write");
    one_line_exit_2(
        &ibrod(d, &["run", "--resume", "bare.ckpt"]),
        &["--resume", "bare.ckpt", "advection history", "trapezoidal"],
    );
    // The checkpoint with its history continues.
    ibrod_ok(d, &["run", "--resume", "t.ckpt", "--quiet", "--steps", "7"]);
}

#[test]
fn a_study_point_continues_from_its_checkpoint() {
    let scene = small(&[]);
    let dir = common::tempdir();
    let until = Some(0.5);
    // The checkpoint an interrupted point would have left, 20 steps in.
    let ck = dir.path().join(format!("{}.ckpt", run_key(&scene, until)));
    let first = RunOptions {
        until,
        steps: Some(20),
        checkpoint: Some(CheckpointPlan {
            path: ck.clone(),
            schedule: ibrod::simulation::Schedule::Never,
            outputs: Vec::new(),
            summary_json: None,
        }),
        ..Default::default()
    };
    run_scene(&scene, &first, None).expect("first part");
    let opts = RunOptions {
        until,
        ..Default::default()
    };
    let (resumed, _) = run_resumable(&scene, &opts, Some(dir.path()), None).expect("resumed");
    assert_eq!(resumed.resumed_from.map(|r| r.0), Some(20));
    assert!(!ck.exists(), "a finished point removes its checkpoint");
    let (whole, _) = run_scene(&scene, &opts, None).expect("whole");
    assert_eq!(summary_bits(&resumed), summary_bits(&whole));
    // A checkpoint of another run under this point's name is refused.
    let other = small(&["rod.twist=3pi"]);
    run_scene(
        &other,
        &RunOptions {
            until,
            steps: Some(5),
            checkpoint: Some(CheckpointPlan {
                path: ck.clone(),
                schedule: ibrod::simulation::Schedule::Never,
                outputs: Vec::new(),
                summary_json: None,
            }),
            ..Default::default()
        },
        None,
    )
    .expect("other");
    let e = run_resumable(&scene, &opts, Some(dir.path()), None).unwrap_err();
    assert!(e.to_string().contains("another run"), "{e}");
}

#[test]
fn a_sweep_does_not_reuse_results_made_with_other_settings() {
    let dir = common::tempdir();
    let d = dir.path();
    let sweep = |until: &str| {
        ibrod(
            d,
            &with_small(&[
                "sweep",
                "loop",
                "--vary",
                "rod.twist=1pi,2pi",
                "--until",
                until,
                "--jobs",
                "1",
                "--out",
                "r.jsonl",
            ]),
        )
    };
    let out = sweep("0.05");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let again = sweep("0.05");
    assert!(String::from_utf8_lossy(&again.stdout).contains("2 already done"));
    // Another end time with the same --out: refused, not silently reused.
    one_line_exit_2(&sweep("0.1"), &["r.jsonl", "other settings"]);
}

/// The resume command a stopped run prints finishes that run as it was
/// asked: to its own end time (not the preset's), into a piece beside its
/// own recording, and to the same result as a run that never stopped.
#[cfg(unix)]
#[test]
fn the_printed_resume_command_alone_finishes_the_run_as_asked() {
    let dir = common::tempdir();
    let d = dir.path();
    // A fine step so the run is still going when it is stopped.
    let run = |extra: &[&str]| {
        let mut args = with_small(&["run", "loop", "--set", "time.step=0.0002", "--until", "3"]);
        args.extend_from_slice(extra);
        args.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let child = Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(d)
        .args(run(&[
            "--quiet",
            "--checkpoint",
            "c.ckpt",
            "--checkpoint-every",
            "0.05",
            "--out",
            "part.mcap",
        ]))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    wait_for(&d.join("c.ckpt"), Duration::from_secs(120));
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill")
        .success());
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    let line = err
        .lines()
        .find_map(|l| l.split("continue with: ").nth(1))
        .expect("a resume command");
    assert_eq!(line.trim(), "ibrod run --resume c.ckpt");
    let stopped_at = checkpoint::read(&d.join("c.ckpt"))
        .expect("ckpt")
        .header
        .steps;
    assert!(
        stopped_at > 0 && stopped_at < 15_000,
        "stopped at {stopped_at}"
    );
    // The printed command, as printed (plus a summary file to compare).
    ibrod_ok(
        d,
        &[
            "run",
            "--resume",
            "c.ckpt",
            "--quiet",
            "--summary-json",
            "resumed.json",
        ],
    );
    let piece = format!("part-from-{stopped_at}.mcap");
    assert!(d.join(&piece).exists(), "{piece} beside part.mcap");
    assert!(!d.join("recordings").exists(), "nothing written elsewhere");
    let unbroken: Vec<String> = run(&[
        "--quiet",
        "--summary-json",
        "whole.json",
        "--out",
        "whole.mcap",
    ]);
    let unbroken: Vec<&str> = unbroken.iter().map(String::as_str).collect();
    ibrod_ok(d, &unbroken);
    let summary = |name: &str| {
        let mut v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join(name)).expect("summary")).expect("json");
        let m = v.as_object_mut().expect("object");
        for k in ["wall_seconds", "steps_per_second", "files", "resumed_from"] {
            m.remove(k);
        }
        v
    };
    let (resumed, whole) = (summary("resumed.json"), summary("whole.json"));
    assert_eq!(resumed["time"], whole["time"]);
    assert_eq!(resumed, whole);
    // The two pieces read as one timeline with the unbroken run's steps.
    let joined = read_pieces(&[d.join(&piece), d.join("part.mcap")]).expect("pieces");
    let one = read_recording(&d.join("whole.mcap")).expect("whole");
    assert_eq!(joined.step_range(), one.step_range());
    assert_eq!(joined.scalars.len(), one.scalars.len());
}

#[test]
fn a_run_resumed_mid_way_settles_where_the_unbroken_one_does() {
    // The straight preset at 16³ comes to rest at about 300 s under the
    // settle rule (its twist swings about its rest value until the fluid's
    // kinetic energy has fallen to its bound); stopped half way and resumed
    // from its checkpoint, it carries the rule's samples and stops at the
    // same step.
    let mut s = Scene::load("straight").expect("preset");
    for a in [
        "fluid.grid=16",
        "kernel.width=0.625",
        "rod.points=24",
        "time.settle=1e-3",
        "time.end=400",
    ] {
        s.set(a).unwrap_or_else(|e| panic!("{a}: {e}"));
    }
    let scene = s.validate().expect("valid");
    let dir = common::tempdir();
    let (whole, _) = run_scene(&scene, &RunOptions::default(), None).expect("whole run");
    assert_eq!(whole.settled, Some(true), "{:?}", whole.settle_report);
    assert!(whole.steps > 100, "settled after {} steps", whole.steps);
    let ck = dir.path().join("half.ckpt");
    let first = RunOptions {
        steps: Some(whole.steps / 2),
        checkpoint: Some(CheckpointPlan {
            path: ck.clone(),
            schedule: ibrod::simulation::Schedule::Never,
            outputs: Vec::new(),
            summary_json: None,
        }),
        ..Default::default()
    };
    let (part, _) = run_scene(&scene, &first, None).expect("first half");
    assert_eq!(part.settled, Some(false));
    let c = checkpoint::read(&ck).expect("checkpoint readable");
    let kept = c
        .header
        .progress
        .settle
        .as_ref()
        .expect("the checkpoint keeps the settle state");
    assert!(kept.samples >= 2, "{kept:?}");
    let resumed_scene = ibrod::run::resumed_scene(&c, &ck).expect("scene");
    let second = RunOptions {
        resume: Some(c),
        ..Default::default()
    };
    let (rest, _) = run_scene(&resumed_scene, &second, None).expect("resumed half");
    assert_eq!(rest.settled, Some(true));
    assert_eq!(rest.steps, whole.steps);
    assert_eq!(rest.time.to_bits(), whole.time.to_bits());
    assert_eq!(summary_bits(&rest), summary_bits(&whole));
    assert_eq!(rest.settle_report, whole.settle_report);
}

/// A run killed with SIGKILL after a checkpoint and resumed from it: the
/// pieces joined hold every row and frame of an unbroken run (the
/// recordings are flushed before each checkpoint, so none of the steps
/// between the last flush and the checkpoint is lost at the join; here the
/// recordings are flushed at checkpoints only, so that wherever the kill
/// falls the files would otherwise lag the checkpoint), and the resume
/// rewrites the stopped run's summary file.
#[test]
fn a_killed_run_and_its_resume_join_without_losing_a_row_and_rewrite_its_summary() {
    let dir = common::tempdir();
    let d = dir.path();
    // The killed run is asked for far more than the test runs, so that
    // however late the kill falls on a loaded machine it falls mid-run; the
    // resume and the unbroken run then stop at the same step count.
    let until = "1000";
    let mut child = Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(d)
        .args(with_small(&[
            "run",
            "loop",
            "--quiet",
            "--until",
            until,
            "--checkpoint",
            "k.ckpt",
            "--checkpoint-every",
            "0.3",
            "--out",
            "k.mcap",
            "--out",
            "k.rrd",
            "--summary-json",
            "k.json",
            "--set",
            "record.flush_every=\"never\"",
        ]))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    wait_for(&d.join("k.ckpt"), Duration::from_secs(120));
    // Let it write a few more checkpoints between its flushes (a checkpoint
    // every 15 steps), and kill it as soon as it has: a fixed wait could
    // outlast the whole run on a quiet machine.
    let start = Instant::now();
    while checkpoint::read(&d.join("k.ckpt")).map_or(0, |c| c.header.steps) < 45 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no third checkpoint"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    let at = checkpoint::read(&d.join("k.ckpt"))
        .expect("checkpoint")
        .header
        .steps;
    assert!(at > 0, "killed at step {at}, before its first checkpoint");
    let total = (at + 90).to_string();
    // A stale summary, as a killed run cannot write one.
    std::fs::write(d.join("k.json"), "{}").unwrap();
    ibrod_ok(
        d,
        &["run", "--resume", "k.ckpt", "--quiet", "--steps", &total],
    );
    ibrod_ok(
        d,
        &with_small(&[
            "run", "loop", "--quiet", "--until", until, "--steps", &total, "--out", "w.mcap",
            "--out", "w.rrd",
        ]),
    );
    for ext in ["mcap", "rrd"] {
        let piece = d.join(format!("k-from-{at}.{ext}"));
        let joined = read_pieces(&[d.join(format!("k.{ext}")), piece]).expect("pieces");
        let whole = read_recording(&d.join(format!("w.{ext}"))).expect("whole");
        let rows =
            |r: &ibrod::playback::Recording| r.scalars.iter().map(|s| s.step).collect::<Vec<_>>();
        let frames =
            |r: &ibrod::playback::Recording| r.geometry.iter().map(|g| g.step).collect::<Vec<_>>();
        assert_eq!(rows(&joined), rows(&whole), "{ext}: rows");
        assert_eq!(frames(&joined), frames(&whole), "{ext}: frames");
        assert!(!joined.truncated, "{ext}: the last piece is whole");
    }
    // The resume rewrote the run's summary file with the whole run's.
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("k.json")).expect("summary")).expect("json");
    assert_eq!(s["steps"].to_string(), total, "{s}");
    assert_eq!(s["resumed_from"]["step"], at, "{s}");
}

/// A resume never writes over a recording that holds the run before its
/// checkpoint.
#[test]
fn a_resume_refuses_to_write_over_an_earlier_piece() {
    let dir = common::tempdir();
    let d = dir.path();
    ibrod_ok(
        d,
        &with_small(&[
            "run",
            "loop",
            "--quiet",
            "--steps",
            "5",
            "--until",
            "1",
            "--checkpoint",
            "c.ckpt",
            "--out",
            "p.mcap",
        ]),
    );
    ibrod_ok(d, &["run", "--resume", "c.ckpt", "--quiet", "--steps", "9"]);
    assert!(d.join("p-from-5.mcap").exists());
    let before: Vec<u8> = std::fs::read(d.join("p.mcap")).unwrap();
    for (args, must) in [
        (
            vec!["--out", "p.mcap"],
            "--out p.mcap: is p.mcap, a recording of this run before step 9",
        ),
        (
            vec!["--out", "./p-from-5.mcap"],
            "--out ./p-from-5.mcap: is p-from-5.mcap",
        ),
        (
            vec!["--summary-json", "p.mcap"],
            "--summary-json p.mcap: is p.mcap",
        ),
    ] {
        let mut all = vec!["run", "--resume", "c.ckpt", "--quiet"];
        all.extend(args);
        let out = common::ibrod(d, &all);
        one_line_exit_2(
            &out,
            &[must, "a resumed run writes a new piece (by default"],
        );
    }
    assert_eq!(
        std::fs::read(d.join("p.mcap")).unwrap(),
        before,
        "untouched"
    );
    // The piece the resume writes by default is new, and allowed.
    ibrod_ok(
        d,
        &["run", "--resume", "c.ckpt", "--quiet", "--steps", "12"],
    );
    assert!(d.join("p-from-9.mcap").exists());
}

/// Every long command stops on SIGTERM (a scheduler's stop) within a few
/// seconds, in the step it is taking, and exits 130.
#[cfg(unix)]
#[test]
fn every_long_command_stops_on_sigterm_and_exits_130() {
    let dir = common::tempdir();
    let d = dir.path();
    let commands: Vec<Vec<&str>> = vec![
        with_small(&[
            "sweep",
            "loop",
            "--vary",
            "rod.twist=1pi,2pi,3pi,4pi",
            "--until",
            "500",
            "--out",
            "s.jsonl",
            "--jobs",
            "1",
        ]),
        vec!["converge", "convergence", "--grids", "64,128"],
        vec!["validate", "--quick", "--out", "v.jsonl"],
        vec!["stability", "--grids", "64", "--steps", "100000"],
        vec![
            "bench",
            "--grid",
            "64",
            "--steps",
            "100000",
            "--no-recording",
        ],
        vec!["bench", "--fft-only", "--grid", "128", "--steps", "100000"],
        vec!["calibrate", "--boxes", "20,40"],
        with_small(&["critical-twist", "--until", "500"]),
    ];
    let children: Vec<(Vec<&str>, std::process::Child)> = commands
        .into_iter()
        .map(|args| {
            let child = Command::new(env!("CARGO_BIN_EXE_ibrod"))
                .current_dir(d)
                .args(&args)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .expect("spawn");
            (args, child)
        })
        .collect();
    // Each has installed its handler and is in its loop by now.
    std::thread::sleep(Duration::from_secs(3));
    for (_, child) in &children {
        let pid = child.id().to_string();
        assert!(Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .expect("kill")
            .success());
    }
    let signalled = Instant::now();
    for (args, child) in children {
        let out = child.wait_with_output().expect("wait");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    // Within a step: the slowest here (a 128³ transform pair, a 256³ box
    // step on a loaded machine) takes seconds, not minutes.
    assert!(
        signalled.elapsed() < Duration::from_secs(60),
        "took {:?} to stop",
        signalled.elapsed()
    );
}
