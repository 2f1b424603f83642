//! The Slurm job scripts of `assets/slurm/` without a cluster: the array
//! tasks run one after another with the Slurm variables set as Slurm sets
//! them, then the merge job; the merged result must equal a single-process
//! run of the same study (the solver is deterministic), wall times aside.

use crate::common;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

const SMALL: &str = "--set fluid.grid=16 --set kernel.width=0.625 --set rod.points=20";

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/slurm")
        .join(name)
}

/// Runs a job script with bash as Slurm would run array task `task` of
/// `count` (or the merge job when `task` is `None`).
fn run_job(name: &str, out_dir: &Path, study: &str, task: Option<(usize, usize)>) {
    let mut c = Command::new("bash");
    c.arg(script(name))
        .env("IBROD", env!("CARGO_BIN_EXE_ibrod"))
        .env("OUT_DIR", out_dir)
        .env("STUDY", study)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT")
        .current_dir(out_dir);
    if let Some((i, n)) = task {
        c.env("SLURM_ARRAY_TASK_ID", i.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", n.to_string());
    }
    let out = c.output().expect("bash");
    assert!(
        out.status.success(),
        "{name} task {task:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn ibrod(dir: &Path, args: &str) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(dir)
        .args(args.split_whitespace())
        .output()
        .expect("ibrod");
    assert!(
        out.status.code() == Some(0) || out.status.code() == Some(1),
        "{args}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A JSON value with every wall-clock figure removed.
fn without_wall_time(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.remove("wall_seconds");
            m.remove("seconds");
            m.remove("steps_per_second");
            for x in m.values_mut() {
                without_wall_time(x);
            }
        }
        Value::Array(a) => a.iter_mut().for_each(without_wall_time),
        _ => {}
    }
}

fn lines(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).expect("json line");
            without_wall_time(&mut v);
            v
        })
        .collect()
}

/// The critical-twist table without its wall-clock column (the last one of
/// each probe line, which starts with the probe's number).
fn table_without_times(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| !l.starts_with("wrote"))
        .map(|l| {
            let mut w: Vec<&str> = l.split_whitespace().collect();
            if w.first().is_some_and(|f| f.parse::<u32>().is_ok()) {
                w.pop();
            }
            w.join(" ")
        })
        .collect()
}

#[test]
fn the_sweep_array_and_its_merge_equal_one_process() {
    let dir = common::tempdir();
    let d = dir.path();
    let study =
        format!("loop --vary rod.twist=1pi,2pi,3pi --vary rod.curvature=0,1 --until 0.1 {SMALL}");
    for i in 0..3 {
        run_job("sweep.sbatch", d, &study, Some((i, 3)));
    }
    // A rerun of a task finds its points done (resume after a partial failure).
    run_job("sweep.sbatch", d, &study, Some((1, 3)));
    run_job("sweep-merge.sbatch", d, "", None);
    ibrod(d, &format!("sweep {study} --jobs 1 --out single.jsonl"));
    let merged = lines(&d.join("sweep.jsonl"));
    assert_eq!(merged.len(), 6);
    assert_eq!(merged, lines(&d.join("single.jsonl")));
    assert!(d.join("sweep.csv").exists());
}

#[test]
fn the_critical_twist_array_and_its_merge_equal_one_process() {
    let dir = common::tempdir();
    let d = dir.path();
    let study =
        format!("--kappa 0,1.5 --viscosity 0.01,1 --lo 1pi --hi 5pi --tol 2pi --until 0.2 {SMALL}");
    for i in 0..3 {
        run_job("critical.sbatch", d, &study, Some((i, 3)));
    }
    run_job("critical-merge.sbatch", d, "", None);
    let single = ibrod(
        d,
        &format!("critical-twist {study} --threads 1 --out single.jsonl"),
    );
    let merged = std::fs::read_to_string(d.join("critical.txt")).expect("table");
    assert_eq!(table_without_times(&merged), table_without_times(&single));
    let m: Vec<Value> = lines(&d.join("critical.jsonl"))
        .into_iter()
        .map(|v| v["result"].clone())
        .collect();
    let s: Vec<Value> = lines(&d.join("single.jsonl"))
        .into_iter()
        .map(|v| v["result"].clone())
        .collect();
    assert_eq!(m.len(), 4);
    assert_eq!(m, s);
    assert!(d.join("critical.png").exists());
    // The same command again reads every pair back instead of running it.
    let again = ibrod(
        d,
        &format!("critical-twist {study} --threads 1 --out single.jsonl"),
    );
    assert_eq!(table_without_times(&again), table_without_times(&single));
}

#[test]
fn the_validation_array_and_its_merge_equal_one_process() {
    let dir = common::tempdir();
    let d = dir.path();
    let study = format!("--quick --rows R1,R2,R4 {SMALL}");
    for i in 0..2 {
        run_job("validate.sbatch", d, &study, Some((i, 2)));
    }
    run_job("validate-merge.sbatch", d, "", None);
    let single = ibrod(d, &format!("validate {study} --threads 1 --json"));
    let mut single: Value = serde_json::from_str(&single).expect("json");
    let mut merged: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("validate.json")).unwrap())
            .expect("json");
    without_wall_time(&mut single);
    without_wall_time(&mut merged);
    assert_eq!(merged["rows"].as_array().map(|r| r.len()), Some(3));
    assert_eq!(merged, single);
}
