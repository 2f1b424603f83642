//! Parameter sweeps: the cartesian product of varied scene keys, one run per
//! point, results as JSON lines (written and flushed as each point finishes,
//! so an interrupted sweep resumes) and CSV. Points run concurrently, each on
//! a one-thread solver pool, so every result is bit-identical to a one-thread
//! run of the same point.

use crate::error::StudyError;
use crate::record::schema::{contact_sites_json, energies_json, fields_of, Group};
use crate::run::{run_key, run_resumable, with_step_halving, RunOptions};
use crate::scene::{parse_number_text, split_pi, Scene};
use crate::simulation::INTERRUPTED;
use crate::time_step::TimeStep;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::collections::HashSet;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// One varied key and the values it takes, as scene-value text.
#[derive(Clone, Debug, PartialEq)]
pub struct Vary {
    /// Dotted scene key, e.g. `rod.twist`.
    pub key: String,
    /// Values as given to `Scene::set`, e.g. `"1.25pi"`.
    pub values: Vec<String>,
}

fn bad(flag: &str, value: &str, allowed: &str) -> StudyError {
    StudyError::BadFlag {
        flag: flag.into(),
        value: value.into(),
        allowed: allowed.into(),
    }
}

/// Formats `v` without floating-point noise (rounded to 9 decimal places).
pub fn clean_number(v: f64) -> String {
    let r = (v * 1e9).round() / 1e9;
    if r == 0.0 {
        "0".into()
    } else {
        format!("{r}")
    }
}

impl Vary {
    /// Parses `KEY=LO..HI:STEP` (inclusive range; `pi` multiples allowed,
    /// e.g. `rod.twist=1pi..4.75pi:0.25pi`) or `KEY=V1,V2,...`.
    pub fn parse(arg: &str) -> Result<Vary, StudyError> {
        const ALLOWED: &str =
            "expected KEY=LO..HI:STEP (e.g. rod.twist=1pi..4.75pi:0.25pi) or KEY=V1,V2,... (e.g. fluid.viscosity=0.01,0.1,1)";
        let (key, spec) = arg
            .split_once('=')
            .ok_or_else(|| bad("--vary", arg, ALLOWED))?;
        let key = key.trim().to_string();
        if key.is_empty() || spec.trim().is_empty() {
            return Err(bad("--vary", arg, ALLOWED));
        }
        let values = if let Some((range, step)) = spec.split_once(':') {
            let (lo, hi) = range
                .split_once("..")
                .ok_or_else(|| bad("--vary", arg, ALLOWED))?;
            let parts = [lo, hi, step].map(split_pi);
            let [Some((lo, p1)), Some((hi, p2)), Some((step, p3))] = parts else {
                return Err(bad("--vary", arg, ALLOWED));
            };
            if !(p1 == p2 && p2 == p3) {
                return Err(bad(
                    "--vary",
                    arg,
                    "LO, HI and STEP must all be multiples of pi or all plain numbers",
                ));
            }
            if !(step > 0.0) || !(hi >= lo) || !lo.is_finite() || !hi.is_finite() {
                return Err(bad("--vary", arg, "needs LO <= HI and STEP > 0"));
            }
            let n = ((hi - lo) / step + 1e-9).floor() as usize + 1;
            if n > 100_000 {
                return Err(bad("--vary", arg, "at most 100000 values per key"));
            }
            (0..n)
                .map(|i| {
                    let v = clean_number(lo + i as f64 * step);
                    if p1 {
                        format!("{v}pi")
                    } else {
                        v
                    }
                })
                .collect()
        } else {
            let v: Vec<String> = spec.split(',').map(|s| s.trim().to_string()).collect();
            if v.iter().any(|s| s.is_empty()) {
                return Err(bad("--vary", arg, ALLOWED));
            }
            v
        };
        Ok(Vary { key, values })
    }
}

/// One point of a sweep: its index in the full product and its assignments.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPoint {
    /// Index in the cartesian product (last key fastest).
    pub index: usize,
    /// `(key, value text)` per varied key, in `--vary` order.
    pub values: Vec<(String, String)>,
}

impl SweepPoint {
    /// The identity used to resume and merge: `key=value,key=value`.
    pub fn id(&self) -> String {
        self.values
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(",")
    }
}

/// The cartesian product of `varies` (the last key varies fastest).
pub fn points(varies: &[Vary]) -> Vec<SweepPoint> {
    let total: usize = varies.iter().map(|v| v.values.len()).product();
    (0..total)
        .map(|index| {
            let mut rest = index;
            let mut values = vec![(String::new(), String::new()); varies.len()];
            for (slot, v) in varies.iter().enumerate().rev() {
                let n = v.values.len();
                values[slot] = (v.key.clone(), v.values[rest % n].clone());
                rest /= n;
            }
            SweepPoint { index, values }
        })
        .collect()
}

/// Parses `--shard I/N` (0-based `I < N`).
pub fn parse_shard(s: &str) -> Result<(usize, usize), StudyError> {
    let allowed = "expected I/N with 0 <= I < N, e.g. 0/4";
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| bad("--shard", s, allowed))?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad("--shard", s, allowed))?,
        n.trim().parse().map_err(|_| bad("--shard", s, allowed))?,
    );
    if n == 0 || i >= n {
        return Err(bad("--shard", s, allowed));
    }
    Ok((i, n))
}

/// The shard from `SLURM_ARRAY_TASK_ID` / `SLURM_ARRAY_TASK_COUNT` (the ID is
/// taken relative to `SLURM_ARRAY_TASK_MIN` when that is set), if both are set.
pub fn slurm_shard() -> Option<Result<(usize, usize), StudyError>> {
    let id = std::env::var("SLURM_ARRAY_TASK_ID").ok()?;
    let count = std::env::var("SLURM_ARRAY_TASK_COUNT").ok()?;
    let min = std::env::var("SLURM_ARRAY_TASK_MIN")
        .ok()
        .and_then(|m| m.parse::<usize>().ok())
        .unwrap_or(0);
    let text = format!("{id}/{count}");
    Some(
        match (id.parse::<usize>(), count.parse::<usize>()) {
            (Ok(i), Ok(n)) if i >= min => Ok(format!("{}/{n}", i - min)),
            _ => Err(bad(
                "SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT",
                &text,
                "must be integers",
            )),
        }
        .and_then(|s| parse_shard(&s)),
    )
}

/// The shard a study process runs: `--shard I/N` when given, else the
/// Slurm array task's, else the whole study `(0, 1)`. A part of a study
/// (N > 1) must write its results to a file (`has_out`); `results` names
/// what it writes ("results", "rows") in the refusal.
pub fn resolve_shard(
    flag: Option<&str>,
    has_out: bool,
    results: &str,
) -> Result<(usize, usize), StudyError> {
    let shard = match flag {
        Some(s) => parse_shard(s)?,
        None => slurm_shard().transpose()?.unwrap_or((0, 1)),
    };
    if shard.1 > 1 && !has_out {
        return Err(bad(
            "--shard",
            &format!("{}/{}", shard.0, shard.1),
            &format!("a shard needs --out FILE for its {results}"),
        ));
    }
    Ok(shard)
}

/// What a sweep runs.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Preset name or scene file.
    pub scene: String,
    /// Fixed overrides applied before the varied keys.
    pub sets: Vec<String>,
    /// Varied keys.
    pub vary: Vec<Vary>,
    /// JSON-lines results file (appended to; points already in it are skipped).
    pub out: PathBuf,
    /// CSV file written from the whole results file at the end.
    pub csv: Option<PathBuf>,
    /// Points run concurrently.
    pub jobs: usize,
    /// `(I, N)`: run only points with `index % N == I`.
    pub shard: (usize, usize),
    /// End-time override, s.
    pub until: Option<f64>,
    /// Ctrl-C flag: unfinished points are not written.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Wall-clock seconds between a running point's checkpoints (in
    /// [`checkpoint_dir`]); an interrupted point continues from its
    /// checkpoint when the sweep is run again.
    pub checkpoint_every: Option<f64>,
}

/// Where a study with results file `out` keeps its running points'
/// checkpoints: `OUT.checkpoints/` beside it.
pub fn checkpoint_dir(out: &Path) -> PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(".checkpoints");
    out.with_file_name(name)
}

/// The largest sweep product ibrod builds (points are validated up front).
pub const MAX_POINTS: usize = 100_000;

/// What a sweep did.
#[derive(Clone, Debug, Default)]
pub struct SweepReport {
    /// Points in the full product.
    pub total: usize,
    /// Points of this shard.
    pub in_shard: usize,
    /// Points skipped because the results file already had them.
    pub skipped: usize,
    /// Points run now.
    pub ran: usize,
    /// Points whose run failed (recorded with an `error`).
    pub failed: usize,
    /// True if interrupted before all points ran.
    pub interrupted: bool,
}

/// Builds the scene of one point: base scene, `sets`, then the point's values.
pub fn point_scene(base: &Scene, sets: &[String], p: &SweepPoint) -> Result<Scene, StudyError> {
    let mut s = base.clone();
    for a in sets {
        s.set(a)?;
    }
    for (k, v) in &p.values {
        s.set(&format!("{k}={v}"))?;
    }
    Ok(s)
}

/// How a study runs one of its points.
#[derive(Clone, Debug, Default)]
pub struct PointRun {
    /// End-time override, s.
    pub until: Option<f64>,
    /// Ctrl-C flag.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Directory for the running point's checkpoint (none: no checkpoints).
    pub checkpoints: Option<PathBuf>,
    /// Wall-clock interval between checkpoints.
    pub checkpoint_every: Option<std::time::Duration>,
}

/// Runs one point (no recordings) and returns its JSON record; a run that
/// fails is recorded with its `error` text.
pub fn run_point(
    base: &Scene,
    sets: &[String],
    p: &SweepPoint,
    how: &PointRun,
) -> Result<Value, StudyError> {
    let scene = point_scene(base, sets, p)?.validate()?;
    let opts = RunOptions {
        until: how.until,
        interrupt: how.interrupt.clone(),
        ..Default::default()
    };
    let started = std::time::Instant::now();
    let numeric: Vec<Value> = p
        .values
        .iter()
        .map(|(k, v)| json!({"key": k, "value": v, "number": parse_number_text(v)}))
        .collect();
    let mut rec = json!({"point": p.index, "id": p.id(), "values": numeric,
                         "key": run_key(&scene, how.until)});
    // A point the guard stops is rerun at half the step (at most twice).
    let dir = how.checkpoints.as_deref();
    match with_step_halving(&scene, |sc| {
        run_resumable(sc, &opts, dir, how.checkpoint_every)
    }) {
        Ok(((s, _), dt)) => {
            let e = s.energies;
            let extra = json!({
                "shape": s.shape.name(),
                "contacts": s.contacts.len(),
                "contact_sites": contact_sites_json(&s.contacts),
                "energy": energies_json(e),
                "helix_radius": s.helix.map(|h| h.radius),
                "helix_pitch": s.helix.map(|h| h.rise_per_radian),
                "reynolds": s.reynolds,
                "peak_speed": s.peak_speed,
                "max_curvature": s.diagnostics.max_curvature,
                "peak_bend": s.peak_bend.0,
                "peak_bend_time": s.peak_bend.1,
                "time_step": match dt {
                    TimeStep::Fixed(dt) => Value::from(dt),
                    _ => Value::from("auto"),
                },
                "time": s.time,
                "steps": s.steps,
                "wall_seconds": s.wall_seconds,
                "stopped_early": s.stopped_early,
                "settled": s.settled,
                "error": Value::Null,
            });
            merge_into(&mut rec, extra);
        }
        Err(e) => merge_into(
            &mut rec,
            json!({"shape": Value::Null, "error": e.to_string(),
                   "wall_seconds": started.elapsed().as_secs_f64()}),
        ),
    }
    Ok(rec)
}

fn merge_into(a: &mut Value, b: Value) {
    if let (Some(a), Value::Object(b)) = (a.as_object_mut(), b) {
        a.extend(b);
    }
}

fn io(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        path: path.to_path_buf(),
        reason: crate::output::plain(&e),
    }
}

/// Reads the complete JSON lines of a results file (a torn last line and
/// blank lines are ignored). A missing file reads as empty.
pub fn read_results(path: &Path) -> Result<Vec<Value>, StudyError> {
    let f = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(path, e)),
    };
    let mut out = Vec::new();
    for line in std::io::BufReader::new(f).lines() {
        let line = line.map_err(|e| io(path, e))?;
        if let Ok(v) = serde_json::from_str::<Value>(&line) {
            if v.get("id").is_some() {
                out.push(v);
            }
        }
    }
    Ok(out)
}

/// Runs the sweep; `log` is told one line per finished point.
pub fn run_sweep(
    opts: &SweepOptions,
    log: &(dyn Fn(&str) + Sync),
) -> Result<SweepReport, StudyError> {
    if opts.vary.is_empty() {
        return Err(bad("--vary", "(none)", "give at least one --vary KEY=..."));
    }
    let base = Scene::load(&opts.scene)?;
    let total = opts
        .vary
        .iter()
        .try_fold(1usize, |acc, v| acc.checked_mul(v.values.len()))
        .filter(|&n| n <= MAX_POINTS);
    if total.is_none() {
        let sizes: Vec<String> = opts
            .vary
            .iter()
            .map(|v| v.values.len().to_string())
            .collect();
        return Err(bad(
            "--vary",
            &sizes.join(" x "),
            &format!("the sweep would have over {MAX_POINTS} points; split it"),
        ));
    }
    let all = points(&opts.vary);
    // Check every point's scene before running any, and key it.
    let mut keys = HashMap::new();
    for p in &all {
        let scene = point_scene(&base, &opts.sets, p)?.validate()?;
        keys.insert(p.id(), run_key(&scene, opts.until));
    }
    let (si, sn) = opts.shard;
    let mine: Vec<&SweepPoint> = all.iter().filter(|p| p.index % sn == si).collect();
    // A result is reused only when it was made with the same settings.
    let done = done_ids(&read_results(&opts.out)?, &keys, &opts.out)?;
    let todo: Vec<&SweepPoint> = mine
        .iter()
        .copied()
        .filter(|p| !done.contains(&p.id()))
        .collect();
    let mut report = SweepReport {
        total: all.len(),
        in_shard: mine.len(),
        skipped: mine.len() - todo.len(),
        ..Default::default()
    };
    // Append; start on a fresh line if the previous run was killed mid-line.
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .read(true)
        .open(&opts.out)
        .map_err(|e| io(&opts.out, e))?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    if len > 0 {
        let text = std::fs::read(&opts.out).map_err(|e| io(&opts.out, e))?;
        if text.last() != Some(&b'\n') {
            file.write_all(b"\n").map_err(|e| io(&opts.out, e))?;
        }
    }
    let writer = Mutex::new(file);
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let first_error: Mutex<Option<StudyError>> = Mutex::new(None);
    let stop = || {
        opts.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    };
    let jobs = opts.jobs.max(1).min(todo.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                let pool = match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
                    Ok(p) => p,
                    Err(e) => {
                        first_error.lock().unwrap().get_or_insert(io(&opts.out, e));
                        return;
                    }
                };
                loop {
                    if stop() || first_error.lock().unwrap().is_some() {
                        return;
                    }
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(p) = todo.get(k) else { return };
                    let how = PointRun {
                        until: opts.until,
                        interrupt: opts.interrupt.clone(),
                        checkpoints: Some(checkpoint_dir(&opts.out)),
                        checkpoint_every: opts
                            .checkpoint_every
                            .map(std::time::Duration::from_secs_f64),
                    };
                    let rec = pool.install(|| run_point(&base, &opts.sets, p, &how));
                    let rec = match rec {
                        Ok(r) => r,
                        Err(e) => {
                            first_error.lock().unwrap().get_or_insert(e);
                            return;
                        }
                    };
                    if rec["stopped_early"].as_str() == Some(INTERRUPTED) {
                        return;
                    }
                    if !rec["error"].is_null() {
                        failed.fetch_add(1, Ordering::SeqCst);
                    }
                    let line = rec.to_string();
                    {
                        let mut w = writer.lock().unwrap();
                        let r = writeln!(w, "{line}").and_then(|_| w.flush());
                        if let Err(e) = r {
                            first_error.lock().unwrap().get_or_insert(io(&opts.out, e));
                            return;
                        }
                    }
                    let n = finished.fetch_add(1, Ordering::SeqCst) + 1;
                    log(&format!(
                        "[{n}/{}] {} -> {} ({} contact sites) in {:.1} s{}",
                        todo.len(),
                        p.id(),
                        rec["shape"].as_str().unwrap_or("failed"),
                        rec["contacts"].as_u64().unwrap_or(0),
                        rec["wall_seconds"].as_f64().unwrap_or(0.0),
                        rec["error"]
                            .as_str()
                            .map(|e| format!(": {e}"))
                            .unwrap_or_default()
                    ));
                }
            });
        }
    });
    if let Some(e) = first_error.into_inner().unwrap() {
        return Err(e);
    }
    report.ran = finished.load(Ordering::SeqCst);
    report.failed = failed.load(Ordering::SeqCst);
    report.interrupted = report.ran < todo.len();
    if let Some(csv) = &opts.csv {
        write_csv(&read_results(&opts.out)?, csv)?;
    }
    Ok(report)
}

/// The ids of `results` that can be reused: every result whose id is a
/// point of this study must carry that point's [`run_key`]; one made with
/// other settings (another `--set`, `--until` or scene) is refused rather
/// than silently reused.
pub fn done_ids(
    results: &[Value],
    keys: &HashMap<String, String>,
    out: &Path,
) -> Result<HashSet<String>, StudyError> {
    let mut done = HashSet::new();
    for r in results {
        let Some(id) = r["id"].as_str() else { continue };
        let Some(want) = keys.get(id) else { continue };
        match r["key"].as_str() {
            Some(k) if k == want => {
                done.insert(id.to_string());
            }
            found => {
                return Err(StudyError::Io {
                    path: out.to_path_buf(),
                    reason: format!(
                        "holds a result for {id} made with other settings (key {}, these settings {want}); \
                         use another --out, or delete the file to start over",
                        found.unwrap_or("none: an older ibrod")
                    ),
                })
            }
        }
    }
    Ok(done)
}

fn csv_cell(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::String(s) if s.contains([',', '"', '\n']) => {
            format!("\"{}\"", s.replace('"', "\"\""))
        }
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The result fields of a record that [`write_csv`] writes after the shape
/// and the energies, in column order (a column each, named as the field).
const CSV_RESULTS: [&str; 12] = [
    "helix_radius",
    "helix_pitch",
    "reynolds",
    "peak_speed",
    "max_curvature",
    "peak_bend",
    "peak_bend_time",
    "time_step",
    "time",
    "steps",
    "wall_seconds",
    "error",
];

/// Writes records (sorted by point index) as CSV: the point, each varied key
/// as a number, then the results.
pub fn write_csv(records: &[Value], path: &Path) -> Result<(), StudyError> {
    let mut recs: Vec<&Value> = records.iter().collect();
    recs.sort_by_key(|r| r["point"].as_u64().unwrap_or(u64::MAX));
    let keys: Vec<String> = recs
        .first()
        .and_then(|r| r["values"].as_array())
        .map(|a| {
            a.iter()
                .filter_map(|v| v["key"].as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    let mut out = String::from("point");
    for k in &keys {
        out += &format!(",{k}");
    }
    out += ",shape,contacts,contact_sites";
    for f in fields_of(Group::Energies) {
        out += &format!(",energy_{}", f.name);
    }
    for k in CSV_RESULTS {
        out += &format!(",{k}");
    }
    out += "\n";
    for r in recs {
        out += &r["point"].to_string();
        for k in &keys {
            let v = r["values"]
                .as_array()
                .and_then(|a| a.iter().find(|v| v["key"].as_str() == Some(k)))
                .map(|v| v["number"].clone())
                .unwrap_or(Value::Null);
            out += &format!(",{}", csv_cell(&v));
        }
        let sites: Vec<String> = r["contact_sites"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|c| format!("{}-{}", c["first"], c["second"]))
                    .collect()
            })
            .unwrap_or_default();
        out += &format!(
            ",{},{},{}",
            csv_cell(&r["shape"]),
            csv_cell(&r["contacts"]),
            sites.join(" ")
        );
        for f in fields_of(Group::Energies) {
            out += &format!(",{}", csv_cell(&r["energy"][f.name]));
        }
        for k in CSV_RESULTS {
            out += &format!(",{}", csv_cell(&r[k]));
        }
        out += "\n";
    }
    std::fs::write(path, out).map_err(|e| io(path, e))
}

/// The records of a study's shard files (the results format of sweep,
/// critical-twist and validate: JSON lines with an `id`), every id once (a
/// record found twice keeps its first), in the order read. A missing file is
/// an error: a shard that never ran must not pass for an empty one.
pub fn read_shards(inputs: &[PathBuf]) -> Result<Vec<Value>, StudyError> {
    let mut seen = HashSet::new();
    let mut all = Vec::new();
    for p in inputs {
        if !p.exists() {
            return Err(io(p, "no such file"));
        }
        for r in read_results(p)? {
            let id = r["id"].as_str().unwrap_or_default().to_string();
            if seen.insert(id) {
                all.push(r);
            }
        }
    }
    Ok(all)
}

/// Appends one record to a results file and flushes it (a record is either
/// whole in the file or not there: [`read_results`] skips a torn last line).
pub fn append_result(path: &Path, record: &Value) -> Result<(), StudyError> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| io(path, e))?;
    writeln!(f, "{record}")
        .and_then(|_| f.flush())
        .map_err(|e| io(path, e))
}

/// Joins shard result files into one (a point present twice keeps its first
/// record), sorted by point index; returns the number of points written.
pub fn merge(inputs: &[PathBuf], out: &Path, csv: Option<&Path>) -> Result<usize, StudyError> {
    let mut all = read_shards(inputs)?;
    all.sort_by_key(|r| r["point"].as_u64().unwrap_or(u64::MAX));
    let mut text = String::new();
    for r in &all {
        text += &r.to_string();
        text.push('\n');
    }
    std::fs::write(out, text).map_err(|e| io(out, e))?;
    if let Some(c) = csv {
        write_csv(&all, c)?;
    }
    Ok(all.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_ranges_and_lists() {
        let v = Vary::parse("rod.twist=1pi..2pi:0.25pi").unwrap();
        assert_eq!(v.values, ["1pi", "1.25pi", "1.5pi", "1.75pi", "2pi"]);
        // The scene's π grammar (one parser): π, a divisor.
        let v = Vary::parse("rod.twist=π/2..pi:pi/4").unwrap();
        assert_eq!(v.values, ["0.5pi", "0.75pi", "1pi"]);
        let v = Vary::parse("fluid.viscosity=0.01,0.1,1").unwrap();
        assert_eq!(v.values, ["0.01", "0.1", "1"]);
        assert!(Vary::parse("rod.twist=1pi..2:0.25pi").is_err());
        assert!(Vary::parse("rod.twist").is_err());
        let p = points(&[
            Vary::parse("a=1,2").unwrap(),
            Vary::parse("b=3,4,5").unwrap(),
        ]);
        assert_eq!(p.len(), 6);
        assert_eq!(p[4].id(), "a=2,b=4");
        assert_eq!(parse_shard("1/3").unwrap(), (1, 3));
        assert!(parse_shard("3/3").is_err());
        assert_eq!(resolve_shard(Some("1/3"), true, "rows").unwrap(), (1, 3));
        assert_eq!(
            resolve_shard(Some("1/3"), false, "rows")
                .unwrap_err()
                .to_string(),
            "--shard 1/3: a shard needs --out FILE for its rows"
        );
        assert_eq!(resolve_shard(Some("0/1"), false, "rows").unwrap(), (0, 1));
    }
}
