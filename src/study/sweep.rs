//! Parameter sweeps: the cartesian product of varied scene keys, one run per
//! point, results as JSON lines (written and flushed as each point finishes,
//! so an interrupted sweep resumes) and CSV. Points run concurrently, each on
//! a one-thread solver pool, so every result is bit-identical to a one-thread
//! run of the same point.

use crate::diagnostics::ContactSite;
use crate::error::StudyError;
use crate::record::schema::{fields_of, EnergyMap, Group};
use crate::run::{run_key, run_resumable, with_step_halving, RunOptions};
use crate::scene::{parse_number_text, split_pi, Scene};
use crate::simulation::INTERRUPTED;
use crate::study::results::{
    open_for_append, read_results, read_shards, write_line, write_results, ResultLine,
};
use crate::time_step::TimeStep;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::HashMap;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// A CSV column: its name and how a record writes its cell.
type CsvColumn = (&'static str, fn(&SweepRecord) -> String);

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
            if step.is_nan()
                || step <= 0.0
                || lo.is_nan()
                || hi.is_nan()
                || hi < lo
                || !lo.is_finite()
                || !hi.is_finite()
            {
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
    /// Run the points as a continuation ([`run_chain`]): each from the
    /// end state of the one before.
    pub chain: Option<Chain>,
}

/// The order of a continuation's points: along the one varied key's list,
/// each point starting from the state the previous point ended in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Chain {
    /// Up the list (`--continue`).
    Up,
    /// Up the list, then down it again to its first value (`--continue
    /// --there-and-back`); the last value is run once.
    ThereAndBack,
}

/// One point of a continuation: the sweep point of its value, its branch
/// (`up` or `down`) and its place in the chain.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainPoint {
    /// The value's point (its `index` is the place in the chain).
    pub point: SweepPoint,
    /// `"up"` or `"down"`.
    pub branch: &'static str,
}

impl ChainPoint {
    /// The identity used to resume and merge: `up:KEY=VALUE`, `down:KEY=VALUE`.
    pub fn id(&self) -> String {
        format!("{}:{}", self.branch, self.point.id())
    }
}

/// The points of a continuation of `vary` (one key) in the order `chain`
/// runs them.
pub fn chain_points(vary: &Vary, chain: Chain) -> Vec<ChainPoint> {
    let up = vary.values.iter().map(|v| ("up", v));
    let down = vary.values.iter().rev().skip(1).map(|v| ("down", v));
    let order: Vec<(&'static str, &String)> = match chain {
        Chain::Up => up.collect(),
        Chain::ThereAndBack => up.chain(down).collect(),
    };
    order
        .into_iter()
        .enumerate()
        .map(|(index, (branch, v))| ChainPoint {
            point: SweepPoint {
                index,
                values: vec![(vary.key.clone(), v.clone())],
            },
            branch,
        })
        .collect()
}

/// The file a continuation keeps point `k`'s state in, beside its results:
/// its checkpoints while it runs, then its end state, which point `k + 1`
/// starts from.
pub fn chain_state_path(out: &Path, k: usize) -> PathBuf {
    checkpoint_dir(out).join(format!("chain-{k}.ckpt"))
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
    /// The study's settings, written into the point's record.
    pub settings: Option<SweepSettings>,
}

/// What a sweep's points share beyond their varied values, written with
/// each point's record: the settings a merge compares, so that it never
/// joins the shards of two studies.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SweepSettings {
    /// The scene after `--set`, by the keys that differ from Table I's
    /// defaults ([`Scene::non_default_texts`]), the varied keys left out.
    pub scene: std::collections::BTreeMap<String, String>,
    /// Each `--vary` as `KEY=V1,V2,...`, in order.
    pub vary: Vec<String>,
    /// The end time of every point, s (`--until`, or `time.end`).
    pub end_time: f64,
    /// ibrod's version.
    pub version: String,
}

impl SweepSettings {
    /// The settings of a sweep of `base` with `sets`, `vary` and `until`.
    pub fn of(
        base: &Scene,
        sets: &[String],
        vary: &[Vary],
        until: Option<f64>,
    ) -> Result<SweepSettings, StudyError> {
        let mut s = base.clone();
        for a in sets {
            s.set(a)?;
        }
        let varied: Vec<&str> = vary.iter().map(|v| v.key.as_str()).collect();
        let (scene, end_time) = crate::study::results::compared_scene(&s, &varied, until);
        Ok(SweepSettings {
            scene,
            vary: vary
                .iter()
                .map(|v| format!("{}={}", v.key, v.values.join(",")))
                .collect(),
            end_time,
            version: env!("CARGO_PKG_VERSION").to_string(),
        })
    }

    /// As (name, value) texts for a merge ([`ResultLine::settings`]):
    /// the varied keys, the end time, every scene key but the varied ones
    /// and `time.end` (a key at its default is named by its default), the
    /// version.
    pub fn named(&self) -> Vec<(String, String)> {
        use crate::study::results::{named_end_time, named_scene};
        let varied: Vec<&str> = self
            .vary
            .iter()
            .map(|v| v.split_once('=').map_or(v.as_str(), |(k, _)| k))
            .collect();
        let mut out = vec![
            ("--vary".to_string(), self.vary.join(" --vary ")),
            named_end_time(self.end_time),
        ];
        out.extend(named_scene(&self.scene, &varied));
        out.push(("ibrod version".to_string(), self.version.clone()));
        out
    }
}

/// A varied key's value in a [`SweepRecord`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointValue {
    /// Dotted scene key.
    pub key: String,
    /// The value as given (`"1.25pi"`).
    pub value: String,
    /// The value as a number, when it is one (π multiplied out).
    pub number: Option<f64>,
}

/// The time step that held in a point's run: a fixed step (the scene's,
/// or a halving of it), or the policy's name (`auto`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RecordedStep {
    /// A fixed step, s.
    Fixed(f64),
    /// A policy, `auto`.
    Policy(String),
}

/// One line of a sweep's results file: the point, the key of its
/// settings, and its run's result, or the run's `error` (then the results
/// are `null`). Lines written by older ibrods lack some results (`key`,
/// `peak_bend`, `settled`): they read as `None`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SweepRecord {
    /// Index in the cartesian product.
    pub point: usize,
    /// [`SweepPoint::id`].
    pub id: String,
    /// The varied keys' values, in `--vary` order.
    pub values: Vec<PointValue>,
    /// [`run_key`] of the point's settings.
    pub key: Option<String>,
    /// Final shape class.
    pub shape: Option<String>,
    /// Number of final contact sites.
    pub contacts: Option<usize>,
    /// Final contact sites.
    pub contact_sites: Option<Vec<ContactSite>>,
    /// Final energies by field name.
    pub energy: Option<EnergyMap>,
    /// Radius of a final helix, cm.
    pub helix_radius: Option<f64>,
    /// Pitch (rise per radian) of a final helix, cm.
    pub helix_pitch: Option<f64>,
    /// Reynolds number of the peak speed.
    pub reynolds: Option<f64>,
    /// Peak rod point speed, cm/s.
    pub peak_speed: Option<f64>,
    /// Final largest curvature, 1/cm.
    pub max_curvature: Option<f64>,
    /// Peak bending energy, g cm²/s².
    pub peak_bend: Option<f64>,
    /// When the peak bending energy was reached, s.
    pub peak_bend_time: Option<f64>,
    /// The time step that held.
    pub time_step: Option<RecordedStep>,
    /// Simulated time reached, s.
    pub time: Option<f64>,
    /// Steps taken.
    pub steps: Option<u64>,
    /// Wall time, s.
    pub wall_seconds: f64,
    /// Why the run stopped early, if it did.
    pub stopped_early: Option<String>,
    /// With a settle criterion: whether the run ended at rest.
    pub settled: Option<bool>,
    /// Why the run failed, if it did.
    pub error: Option<String>,
    /// The study's settings (absent in lines of older ibrods).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settings: Option<SweepSettings>,
    /// Final total twist `Tw`, turns (absent in lines of older ibrods).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub twist: Option<f64>,
    /// Final writhe `Wr` (absent in lines of older ibrods).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub writhe: Option<f64>,
    /// Final linking number `Lk = Tw + Wr` of a closed rod.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<f64>,
    /// In a continuation: the branch, `up` or `down`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub branch: Option<String>,
    /// In a continuation: the point whose end state this one started from
    /// (its id), absent for the first point, which starts as the scene does.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub started_from: Option<String>,
}

impl ResultLine for SweepRecord {
    const WHAT: &'static str = "sweep result";
    fn id(&self) -> &str {
        &self.id
    }
    fn settings(&self) -> Vec<(String, String)> {
        match &self.settings {
            Some(s) => s.named(),
            None => crate::study::results::unrecorded_settings(),
        }
    }
}

impl SweepRecord {
    /// The number varied key `key` took at this point.
    pub fn varied(&self, key: &str) -> Option<f64> {
        self.values
            .iter()
            .find(|v| v.key == key)
            .and_then(|v| v.number)
    }

    /// The number at dotted path `path` of the record as JSON
    /// (`energy.total`, `helix_radius`), if it is one.
    pub fn number_at(&self, path: &str) -> Option<f64> {
        let v = serde_json::to_value(self).ok()?;
        path.split('.')
            .try_fold(&v, |v, k| v.get(k))
            .and_then(|v| v.as_f64())
    }
}

/// Runs one point (no recordings) and returns its record; a run that
/// fails is recorded with its `error` text.
pub fn run_point(
    base: &Scene,
    sets: &[String],
    p: &SweepPoint,
    how: &PointRun,
) -> Result<SweepRecord, StudyError> {
    let scene = point_scene(base, sets, p)?.validate()?;
    let opts = RunOptions {
        until: how.until,
        interrupt: how.interrupt.clone(),
        ..Default::default()
    };
    let started = std::time::Instant::now();
    let mut rec = SweepRecord {
        point: p.index,
        id: p.id(),
        values: p
            .values
            .iter()
            .map(|(k, v)| PointValue {
                key: k.clone(),
                value: v.clone(),
                number: parse_number_text(v),
            })
            .collect(),
        key: Some(run_key(&scene, how.until)),
        settings: how.settings.clone(),
        ..SweepRecord::default()
    };
    // A point the guard stops is rerun at half the step (at most twice).
    let dir = how.checkpoints.as_deref();
    let result = with_step_halving(&scene, |sc| {
        run_resumable(sc, &opts, dir, how.checkpoint_every)
    });
    record_result(&mut rec, result.map(|((s, _), dt)| (s, dt)), started);
    Ok(rec)
}

/// Fills `rec` with the outcome of its point's run: the final state's
/// figures, or the run's error.
fn record_result(
    rec: &mut SweepRecord,
    result: Result<(crate::simulation::RunSummary, TimeStep), crate::error::SimError>,
    started: std::time::Instant,
) {
    match result {
        Ok((s, dt)) => {
            *rec = SweepRecord {
                shape: Some(s.shape.name().to_string()),
                contacts: Some(s.contacts.len()),
                contact_sites: Some(s.contacts.clone()),
                energy: Some(EnergyMap::of(s.energies)),
                helix_radius: s.helix.map(|h| h.radius),
                helix_pitch: s.helix.map(|h| h.rise_per_radian),
                reynolds: Some(s.reynolds),
                peak_speed: Some(s.peak_speed),
                max_curvature: Some(s.diagnostics.max_curvature),
                peak_bend: Some(s.peak_bend.0),
                peak_bend_time: Some(s.peak_bend.1),
                time_step: Some(match dt {
                    TimeStep::Fixed(dt) => RecordedStep::Fixed(dt),
                    _ => RecordedStep::Policy("auto".into()),
                }),
                time: Some(s.time),
                steps: Some(s.steps),
                wall_seconds: s.wall_seconds,
                stopped_early: s.stopped_early.clone(),
                settled: s.settled,
                error: None,
                twist: Some(s.diagnostics.twist),
                writhe: s.diagnostics.writhe,
                link: s.diagnostics.linking,
                ..std::mem::take(rec)
            };
        }
        Err(e) => {
            rec.error = Some(e.to_string());
            rec.wall_seconds = started.elapsed().as_secs_f64();
        }
    }
}

fn io(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        path: path.to_path_buf(),
        reason: crate::output::plain(&e),
    }
}

/// Runs the sweep; `log` is told one line per finished point.
pub fn run_sweep(
    opts: &SweepOptions,
    log: &(dyn Fn(&str) + Sync),
) -> Result<SweepReport, StudyError> {
    if opts.vary.is_empty() {
        return Err(bad("--vary", "(none)", "give at least one --vary KEY=..."));
    }
    if let Some(chain) = opts.chain {
        return run_chain(opts, chain, log);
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
    let settings = SweepSettings::of(&base, &opts.sets, &opts.vary, opts.until)?;
    // Check every point's scene before running any, and key it.
    let mut keys = HashMap::new();
    for p in &all {
        let scene = point_scene(&base, &opts.sets, p)?.validate()?;
        keys.insert(p.id(), run_key(&scene, opts.until));
    }
    let (si, sn) = opts.shard;
    let mine: Vec<&SweepPoint> = all.iter().filter(|p| p.index % sn == si).collect();
    // A result is reused only when it was made with the same settings.
    let done = done_ids(&read_results::<SweepRecord>(&opts.out)?, &keys, &opts.out)?;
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
    // Append, after cutting a line the previous run was killed writing.
    let writer = Mutex::new(open_for_append(&opts.out)?);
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
                        settings: Some(settings.clone()),
                    };
                    let rec = pool.install(|| run_point(&base, &opts.sets, p, &how));
                    let rec = match rec {
                        Ok(r) => r,
                        Err(e) => {
                            first_error.lock().unwrap().get_or_insert(e);
                            return;
                        }
                    };
                    if rec.stopped_early.as_deref() == Some(INTERRUPTED) {
                        return;
                    }
                    if rec.error.is_some() {
                        failed.fetch_add(1, Ordering::SeqCst);
                    }
                    {
                        let mut w = writer.lock().unwrap();
                        if let Err(e) = write_line(&mut w, &opts.out, &rec) {
                            first_error.lock().unwrap().get_or_insert(e);
                            return;
                        }
                    }
                    let n = finished.fetch_add(1, Ordering::SeqCst) + 1;
                    log(&format!(
                        "[{n}/{}] {} -> {} ({} contact sites) in {:.1} s{}",
                        todo.len(),
                        p.id(),
                        rec.shape.as_deref().unwrap_or("failed"),
                        rec.contacts.unwrap_or(0),
                        rec.wall_seconds,
                        rec.error
                            .as_deref()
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
        write_csv(&read_results::<SweepRecord>(&opts.out)?, csv)?;
    }
    Ok(report)
}

/// Runs a continuation: the points of the one varied key in the order of
/// `chain` ([`chain_points`]), one after another in this process, each
/// started from the end state of the point before (its checkpoint,
/// [`chain_state_path`], with the fluid) and run to rest by the scene's
/// settle rule (`time.settle`, required), `time.end` (or `--until`) the cap.
/// The first point starts as the scene does. Results go to the same results
/// file as a sweep's, a line per point with its `branch` and `started_from`;
/// an interrupted chain resumes at its first unfinished point, from the end
/// state of the one before (kept beside the results). A chain is one
/// sequence: it cannot be split into shards, and `--jobs` does not apply.
pub fn run_chain(
    opts: &SweepOptions,
    chain: Chain,
    log: &(dyn Fn(&str) + Sync),
) -> Result<SweepReport, StudyError> {
    if opts.vary.len() != 1 {
        return Err(bad(
            "--vary",
            &opts
                .vary
                .iter()
                .map(|v| v.key.as_str())
                .collect::<Vec<_>>()
                .join(" --vary "),
            "--continue follows one key along its list: give one --vary",
        ));
    }
    if opts.shard.1 > 1 {
        return Err(bad(
            "--shard",
            &format!("{}/{}", opts.shard.0, opts.shard.1),
            "a continuation is one chain, each point starting from the end of the one before: \
             it runs in one process (give a long chain's parts as sweeps of their own)",
        ));
    }
    let base = Scene::load(&opts.scene)?;
    let points = chain_points(&opts.vary[0], chain);
    let settings = SweepSettings::of(&base, &opts.sets, &opts.vary, opts.until)?;
    let mut scenes = Vec::with_capacity(points.len());
    let mut keys = HashMap::new();
    for (k, c) in points.iter().enumerate() {
        let scene = point_scene(&base, &opts.sets, &c.point)?.validate()?;
        if scene.settle.is_none() {
            return Err(bad(
                "--continue",
                "",
                "each point runs to rest before the next starts from it: set time.settle \
                 (e.g. --set time.settle=1e-3)",
            ));
        }
        // The key names the place in the chain: the same value up and down
        // starts from different states.
        let key = crate::run::run_key_of_text(&format!(
            "{}\n#chain={k}:{}",
            run_key(&scene, opts.until),
            c.id()
        ));
        keys.insert(c.id(), key);
        scenes.push(scene);
    }
    let results = read_results::<SweepRecord>(&opts.out)?;
    let done = done_ids(&results, &keys, &opts.out)?;
    let mut report = SweepReport {
        total: points.len(),
        in_shard: points.len(),
        ..Default::default()
    };
    let dir = checkpoint_dir(&opts.out);
    std::fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
    let mut writer = open_for_append(&opts.out)?;
    let todo = points.len() - points.iter().filter(|c| done.contains(&c.id())).count();
    let stop = || {
        opts.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    };
    for (k, c) in points.iter().enumerate() {
        let id = c.id();
        let here = chain_state_path(&opts.out, k);
        if done.contains(&id) {
            if let Some(r) = results.iter().find(|r| r.id == id) {
                if let Some(e) = &r.error {
                    return Err(io(
                        &opts.out,
                        format!(
                            "holds point {id} of the chain as failed ({e}): the chain cannot go \
                             on from it; use another --out, or delete the file to start over"
                        ),
                    ));
                }
            }
            report.skipped += 1;
            continue;
        }
        if stop() {
            report.interrupted = true;
            break;
        }
        let scene = &scenes[k];
        let start = match k.checked_sub(1) {
            None => None,
            Some(j) => {
                let before = chain_state_path(&opts.out, j);
                if !before.exists() {
                    return Err(io(
                        &before,
                        format!(
                            "is missing: it holds the end state of point {} of the chain, which \
                             point {id} starts from; delete {} to run the chain again",
                            points[j].id(),
                            opts.out.display()
                        ),
                    ));
                }
                let ckpt = crate::checkpoint::read(&before)?;
                Some(
                    crate::start::from_checkpoint(&ckpt, &before, "--continue")
                        .checked(scene)
                        .map_err(|e| io(&before, e.reason))?,
                )
            }
        };
        // A run of this point that was stopped goes on from its checkpoint.
        let partial = match crate::checkpoint::read(&here) {
            Ok(c) if c.header.scene_toml == scene.toml => Some(c),
            _ => None,
        };
        let started = std::time::Instant::now();
        let mut rec = SweepRecord {
            point: k,
            id: id.clone(),
            values: c
                .point
                .values
                .iter()
                .map(|(key, v)| PointValue {
                    key: key.clone(),
                    value: v.clone(),
                    number: parse_number_text(v),
                })
                .collect(),
            key: keys.get(&id).cloned(),
            settings: Some(settings.clone()),
            branch: Some(c.branch.to_string()),
            started_from: k.checked_sub(1).map(|j| points[j].id()),
            ..SweepRecord::default()
        };
        let every = opts
            .checkpoint_every
            .map(std::time::Duration::from_secs_f64);
        let result = with_step_halving(scene, |sc| {
            let resume = partial
                .clone()
                .filter(|p| p.header.time_step == sc.time_step);
            let run = RunOptions {
                until: opts.until,
                interrupt: opts.interrupt.clone(),
                checkpoint: Some(crate::simulation::CheckpointPlan {
                    path: here.clone(),
                    schedule: every.map_or(crate::simulation::Schedule::Never, |d| {
                        crate::simulation::Schedule::WallTime(d)
                    }),
                    outputs: Vec::new(),
                    summary_json: None,
                }),
                start: if resume.is_some() {
                    None
                } else {
                    start.clone()
                },
                resume,
                ..Default::default()
            };
            crate::run::run_scene(sc, &run, None).map(|(s, _)| s)
        });
        record_result(&mut rec, result, started);
        if rec.stopped_early.as_deref() == Some(INTERRUPTED) {
            report.interrupted = true;
            break;
        }
        write_line(&mut writer, &opts.out, &rec)?;
        report.ran += 1;
        log(&format!(
            "[{}/{todo}] {id} -> {} ({} contact sites, Wr {}){} in {:.1} s{}",
            report.ran,
            rec.shape.as_deref().unwrap_or("failed"),
            rec.contacts.unwrap_or(0),
            rec.writhe.map_or("-".into(), |w| format!("{w:.3}")),
            match rec.settled {
                Some(true) => ", at rest",
                Some(false) => ", not at rest by the end time",
                None => "",
            },
            rec.wall_seconds,
            rec.error
                .as_deref()
                .map(|e| format!(": {e}"))
                .unwrap_or_default()
        ));
        if rec.error.is_some() {
            report.failed += 1;
            break;
        }
    }
    if let Some(csv) = &opts.csv {
        write_csv(&read_results::<SweepRecord>(&opts.out)?, csv)?;
    }
    Ok(report)
}

/// The ids of `results` that can be reused: every result whose id is a
/// point of this study must carry that point's [`run_key`]; one made with
/// other settings (another `--set`, `--until` or scene) is refused rather
/// than silently reused.
pub fn done_ids(
    results: &[SweepRecord],
    keys: &HashMap<String, String>,
    out: &Path,
) -> Result<HashSet<String>, StudyError> {
    let mut done = HashSet::new();
    for r in results {
        let id = r.id.as_str();
        let Some(want) = keys.get(id) else { continue };
        match r.key.as_deref() {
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

/// A value as a CSV cell: as its JSON text (empty for `null`, a string
/// bare, quoted when it holds a comma, a quote or a newline).
fn cell<T: Serialize>(v: &T) -> String {
    csv_cell(&serde_json::to_value(v).unwrap_or_default())
}

/// The result columns [`write_csv`] writes after the shape and the
/// energies, in column order (a column each, named as the record's field).
const CSV_RESULTS: [CsvColumn; 17] = [
    ("twist", |r| cell(&r.twist)),
    ("writhe", |r| cell(&r.writhe)),
    ("link", |r| cell(&r.link)),
    ("helix_radius", |r| cell(&r.helix_radius)),
    ("helix_pitch", |r| cell(&r.helix_pitch)),
    ("reynolds", |r| cell(&r.reynolds)),
    ("peak_speed", |r| cell(&r.peak_speed)),
    ("max_curvature", |r| cell(&r.max_curvature)),
    ("peak_bend", |r| cell(&r.peak_bend)),
    ("peak_bend_time", |r| cell(&r.peak_bend_time)),
    ("time_step", |r| cell(&r.time_step)),
    ("time", |r| cell(&r.time)),
    ("steps", |r| cell(&r.steps)),
    ("wall_seconds", |r| cell(&r.wall_seconds)),
    ("error", |r| cell(&r.error)),
    ("branch", |r| cell(&r.branch)),
    ("started_from", |r| cell(&r.started_from)),
];

/// Writes records (sorted by point index) as CSV: the point, each varied key
/// as a number, then the results.
pub fn write_csv(records: &[SweepRecord], path: &Path) -> Result<(), StudyError> {
    let mut recs: Vec<&SweepRecord> = records.iter().collect();
    recs.sort_by_key(|r| r.point);
    let keys: Vec<String> = recs
        .first()
        .map(|r| r.values.iter().map(|v| v.key.clone()).collect())
        .unwrap_or_default();
    let mut out = String::from("point");
    for k in &keys {
        out += &format!(",{k}");
    }
    out += ",shape,contacts,contact_sites";
    for f in fields_of(Group::Energies) {
        out += &format!(",energy_{}", f.name);
    }
    for (k, _) in CSV_RESULTS {
        out += &format!(",{k}");
    }
    out += "\n";
    for r in recs {
        out += &r.point.to_string();
        for k in &keys {
            let v = r.values.iter().find(|v| v.key == *k).and_then(|v| v.number);
            out += &format!(",{}", cell(&v));
        }
        let sites: Vec<String> = r
            .contact_sites
            .iter()
            .flatten()
            .map(|c| format!("{}-{}", c.first, c.second))
            .collect();
        out += &format!(
            ",{},{},{}",
            cell(&r.shape),
            cell(&r.contacts),
            sites.join(" ")
        );
        for f in fields_of(Group::Energies) {
            let v = r.energy.as_ref().and_then(|e| e.get(f.name));
            out += &format!(",{}", cell(&v));
        }
        for (_, get) in CSV_RESULTS {
            out += &format!(",{}", get(r));
        }
        out += "\n";
    }
    crate::output::write_atomic("--csv", path, out.as_bytes())?;
    Ok(())
}

/// Joins shard result files into one (a point present twice keeps its first
/// record), sorted by point index; returns the number of points written.
/// A line that is not a sweep record, or files with none, are refused
/// ([`read_shards`]).
pub fn merge(inputs: &[PathBuf], out: &Path, csv: Option<&Path>) -> Result<usize, StudyError> {
    let mut all: Vec<SweepRecord> = read_shards(inputs)?;
    all.sort_by_key(|r| r.point);
    write_results("-o", out, &all)?;
    if let Some(c) = csv {
        write_csv(&all, c)?;
    }
    Ok(all.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::results::first_difference;

    #[test]
    fn a_sweeps_settings_name_what_differs_and_not_how_it_was_written() {
        let base = Scene::load("straight").unwrap();
        let vary = [Vary::parse("rod.twist=1pi,2pi").unwrap()];
        let of = |sets: &[&str], until: Option<f64>| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            SweepSettings::of(&base, &sets, &vary, until)
                .unwrap()
                .named()
        };
        let plain = of(&["fluid.grid=32"], None);
        // The same values however written; the varied key's base value and
        // the end time given as --set or --until do not count.
        assert_eq!(
            first_difference(
                &of(
                    &["fluid.grid=32", "rod.curvature=1.5", "fluid.density=1"],
                    None
                ),
                &of(
                    &[
                        "fluid.grid=32",
                        "rod.curvature=[1.5, 0]",
                        "fluid.density=1.0",
                        "rod.twist=9pi"
                    ],
                    None
                )
            ),
            None
        );
        assert_eq!(
            first_difference(&of(&["time.end=2"], None), &of(&[], Some(2.0))),
            None
        );
        assert_eq!(
            first_difference(&plain, &of(&["fluid.grid=32", "fluid.viscosity=0.1"], None)),
            Some((
                "fluid.viscosity".into(),
                "0.01 (the default)".into(),
                "0.1".into()
            ))
        );
        let (name, ..) = first_difference(&plain, &of(&["fluid.grid=32"], Some(1.0))).unwrap();
        assert_eq!(name, "the end time (--until)");
        let (name, ..) =
            first_difference(&plain, &of(&["fluid.grid=32", "fluid.model=stokes"], None)).unwrap();
        assert_eq!(name, "fluid.model");
        let other_vary = [Vary::parse("rod.twist=1pi,3pi").unwrap()];
        let sets = vec!["fluid.grid=32".to_string()];
        let o = SweepSettings::of(&base, &sets, &other_vary, None).unwrap();
        assert_eq!(first_difference(&plain, &o.named()).unwrap().0, "--vary");
        // A line of an older ibrod names no settings: it is not mixed with
        // lines that do.
        let old = SweepRecord::default();
        let new = SweepRecord {
            settings: Some(SweepSettings::of(&base, &sets, &vary, None).unwrap()),
            ..SweepRecord::default()
        };
        assert!(first_difference(&old.settings(), &ResultLine::settings(&new)).is_some());
    }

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
