//! Critical twist by bisection on the intrinsic twist τ.
//!
//! Rule: a probe *buckles* when the final state of its run (at the scene's
//! end time) has at least one self-contact site (shape loop, plectoneme or
//! loop+plectoneme, docs/method.md §7); it *relaxes* when it ends straight, ring or
//! helix. Assuming one transition in `[lo, hi]`, bisection keeps `lo` relaxed
//! and `hi` buckled until `hi - lo <= tol`; τc is reported as the midpoint
//! with bounds `[lo, hi]`.

use crate::error::StudyError;
use crate::render::{group_style, plot_lines, Axes, Image, Series};
use crate::run::{run_key, run_resumable, with_step_halving, RunOptions};
use crate::scene::Scene;
use crate::study::results::{append_result, read_results, read_shards, ResultLine};
use crate::study::sweep::checkpoint_dir;
use crate::study::sweep::clean_number;
use crate::time_step::TimeStep;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The stated rule, printed with every result.
pub const RULE: &str = "buckled = the final state (at the end time) has >= 1 self-contact site \
(loop/plectoneme/loop+plectoneme); relaxed = straight, ring or helix. \
Bisection keeps lo relaxed and hi buckled until hi - lo <= tol; tau_c = (lo + hi)/2 +- (hi - lo)/2. \
A probe the instability guard stops is rerun at half the time step (at most twice).";

/// What to bisect.
#[derive(Clone, Debug)]
pub struct CriticalOptions {
    /// Preset name or scene file (default `straight`).
    pub scene: String,
    /// Intrinsic curvature κ1, 1/cm.
    pub kappa: f64,
    /// Viscosity μ, g/(cm s).
    pub viscosity: f64,
    /// Lower bound, in units of π /cm.
    pub lo: f64,
    /// Upper bound, in units of π /cm.
    pub hi: f64,
    /// Bracket width to stop at, in units of π /cm.
    pub tol: f64,
    /// Further overrides (applied before κ, μ and τ).
    pub sets: Vec<String>,
    /// End-time override, s.
    pub until: Option<f64>,
    /// Directory where each probe keeps its checkpoint while it runs and its
    /// result when done (`None`: neither), so an interrupted bisection
    /// continues where it stopped.
    pub checkpoints: Option<PathBuf>,
    /// Ctrl-C / SIGTERM flag.
    pub interrupt: Option<Arc<AtomicBool>>,
}

impl Default for CriticalOptions {
    fn default() -> Self {
        CriticalOptions {
            scene: "straight".into(),
            kappa: 0.0,
            viscosity: 0.01,
            lo: 2.0,
            hi: 5.0,
            tol: 0.05,
            sets: Vec::new(),
            until: None,
            checkpoints: None,
            interrupt: None,
        }
    }
}

/// One run of the bisection (a JSON object of these fields in a result's
/// `probes`, and in a probe's `.probe.json` beside its checkpoint).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    /// τ/π.
    pub tau_over_pi: f64,
    /// Final shape class.
    pub shape: String,
    /// Number of contact sites.
    pub contacts: usize,
    /// True when the probe buckled (the rule above).
    pub buckled: bool,
    /// Final total energy (elastic + kinetic), g cm²/s².
    pub energy: f64,
    /// Final elastic energy, g cm²/s².
    pub elastic: f64,
    /// Simulated time reached, s.
    pub time: f64,
    /// Time step that held, s (the scene's, or a halving of it when the
    /// guard stopped the run at the scene's step; 0 for `auto`).
    pub time_step: f64,
    /// Wall time, s.
    pub wall_seconds: f64,
}

/// The bisection's outcome; as JSON, a [`CriticalRecord`].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(into = "CriticalRecord", from = "CriticalRecord")]
pub struct CriticalResult {
    /// The options used.
    pub options: CriticalOptions,
    /// Final bracket `(lo, hi)` in units of π; `None` if the initial bracket
    /// did not straddle the transition.
    pub bracket: Option<(f64, f64)>,
    /// Every probe in the order run.
    pub probes: Vec<Probe>,
    /// Why the bracket failed, if it did.
    pub note: Option<String>,
}

impl CriticalResult {
    /// τc/π (midpoint of the bracket).
    pub fn tau_c(&self) -> Option<f64> {
        self.bracket.map(|(l, h)| 0.5 * (l + h))
    }

    /// `lo/π` when the first probe, at `lo`, already buckled: then all that
    /// is known is `τc < lo`.
    pub fn upper_bound(&self) -> Option<f64> {
        match (self.bracket, self.probes.first()) {
            (None, Some(p)) if p.buckled && p.tau_over_pi == self.options.lo => Some(p.tau_over_pi),
            _ => None,
        }
    }

    /// Human-readable report.
    pub fn text(&self) -> String {
        let o = &self.options;
        let mut s = format!(
            "critical twist  kappa = {} /cm, mu = {} g/(cm s), scene {}, bracket [{}pi, {}pi], tol {}pi\n",
            o.kappa, o.viscosity, o.scene, o.lo, o.hi, o.tol
        );
        s += &format!("rule            {RULE}\n");
        s += "probe  tau/pi    shape            contacts  buckled  E_total       t_end   dt       wall s\n";
        for (i, p) in self.probes.iter().enumerate() {
            s += &format!(
                "{:>5}  {:<8.4}  {:<15}  {:>8}  {:<7}  {:<12.5e}  {:<6.2}  {:<7}  {:.1}\n",
                i + 1,
                p.tau_over_pi,
                p.shape,
                p.contacts,
                if p.buckled { "yes" } else { "no" },
                p.energy,
                p.time,
                p.time_step,
                p.wall_seconds
            );
        }
        match (self.bracket, &self.note) {
            (Some((l, h)), _) => {
                s += &format!(
                    "tau_c/pi        {:.4} (bounds {:.4} .. {:.4}, +-{:.4})\n",
                    0.5 * (l + h),
                    l,
                    h,
                    0.5 * (h - l)
                )
            }
            (None, Some(n)) => s += &format!("tau_c/pi        not bracketed: {n}\n"),
            (None, None) => {}
        }
        s
    }
}

/// A [`CriticalResult`] as JSON: the settings of the bisection (its
/// options but the flag and the checkpoints), the rule, τc/π with its
/// bounds, and every probe.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CriticalRecord {
    /// Intrinsic curvature κ1, 1/cm.
    pub kappa: f64,
    /// Viscosity μ, g/(cm s).
    pub viscosity: f64,
    /// Preset name or scene file.
    pub scene: String,
    /// Lower bound, units of π.
    pub lo: f64,
    /// Upper bound, units of π.
    pub hi: f64,
    /// Bracket width to stop at, units of π.
    pub tol: f64,
    /// Further overrides.
    pub sets: Vec<String>,
    /// The rule the probes were judged by ([`RULE`]; read back, not used).
    #[serde(default)]
    pub rule: String,
    /// τc/π, the middle of the bounds (written for readers; read back from
    /// the bounds).
    #[serde(default)]
    pub tau_c_over_pi: Option<f64>,
    /// The final bracket `[lo, hi]`, units of π, if the transition was bracketed.
    pub bounds_over_pi: Option<[f64; 2]>,
    /// End-time override, s.
    pub until: Option<f64>,
    /// Why the bracket failed, if it did.
    pub note: Option<String>,
    /// Every probe in the order run.
    pub probes: Vec<Probe>,
}

impl From<CriticalResult> for CriticalRecord {
    fn from(r: CriticalResult) -> CriticalRecord {
        let tau_c_over_pi = r.tau_c();
        let o = r.options;
        CriticalRecord {
            kappa: o.kappa,
            viscosity: o.viscosity,
            scene: o.scene,
            lo: o.lo,
            hi: o.hi,
            tol: o.tol,
            sets: o.sets,
            rule: RULE.into(),
            tau_c_over_pi,
            bounds_over_pi: r.bracket.map(|(l, h)| [l, h]),
            until: o.until,
            note: r.note,
            probes: r.probes,
        }
    }
}

impl From<CriticalRecord> for CriticalResult {
    fn from(v: CriticalRecord) -> CriticalResult {
        CriticalResult {
            options: CriticalOptions {
                scene: v.scene,
                kappa: v.kappa,
                viscosity: v.viscosity,
                lo: v.lo,
                hi: v.hi,
                tol: v.tol,
                sets: v.sets,
                until: v.until,
                ..Default::default()
            },
            bracket: v.bounds_over_pi.map(|[l, h]| (l, h)),
            probes: v.probes,
            note: v.note,
        }
    }
}

/// One line of a critical-twist results file: a (κ, μ) pair's bisection
/// with the pair's index, its id and the key of its settings.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PairRecord {
    /// Index of the pair in the map (κ outer, μ inner).
    pub pair: usize,
    /// `kappa=…,viscosity=…`.
    pub id: String,
    /// [`pair_key`] of the settings.
    pub key: String,
    /// The bisection.
    pub result: CriticalResult,
}

impl ResultLine for PairRecord {
    const WHAT: &'static str = "critical-twist result";
    fn id(&self) -> &str {
        &self.id
    }
}

/// The id of a (κ, μ) pair in a results file.
pub fn pair_id(o: &CriticalOptions) -> String {
    format!("kappa={},viscosity={}", o.kappa, o.viscosity)
}

/// A map of critical twists over (κ, μ) pairs (paper Fig. 8): the study
/// `ibrod critical-twist` runs, one bisection per pair, κ outer.
#[derive(Clone, Debug)]
pub struct CriticalMap {
    /// Options shared by every pair (their `kappa`, `viscosity` are replaced).
    pub base: CriticalOptions,
    /// Curvatures κ, 1/cm.
    pub kappas: Vec<f64>,
    /// Viscosities μ, g/(cm s).
    pub viscosities: Vec<f64>,
    /// `(I, N)`: run only pairs with `index % N == I`.
    pub shard: (usize, usize),
    /// JSON-lines results file: pairs found there with the same settings are
    /// not run again; finished pairs are appended. Probes keep checkpoints
    /// and results in `OUT.checkpoints/`.
    pub out: Option<PathBuf>,
}

/// What [`run_map`] did.
#[derive(Clone, Debug, Default)]
pub struct MapReport {
    /// Results of this shard's pairs (read back or run), in pair order.
    pub results: Vec<CriticalResult>,
    /// Pairs read back from the results file.
    pub skipped: usize,
    /// True if interrupted before every pair of the shard finished.
    pub interrupted: bool,
}

impl CriticalMap {
    /// The options of every pair, in order (κ outer, μ inner).
    pub fn pairs(&self) -> Vec<CriticalOptions> {
        let mut out = Vec::new();
        for &kappa in &self.kappas {
            for &viscosity in &self.viscosities {
                out.push(CriticalOptions {
                    kappa,
                    viscosity,
                    ..self.base.clone()
                });
            }
        }
        out
    }
}

/// The key of a pair's settings: its probes' scene at `lo` and the bracket
/// (a resumed map reuses only results made with the same settings).
pub fn pair_key(o: &CriticalOptions) -> Result<String, StudyError> {
    let scene = probe_scene(o, o.lo)?.validate()?;
    Ok(format!(
        "{}-{:x}-{:x}-{:x}",
        run_key(&scene, o.until),
        o.lo.to_bits(),
        o.hi.to_bits(),
        o.tol.to_bits()
    ))
}

fn io(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        path: path.to_path_buf(),
        reason: crate::output::plain(&e),
    }
}

/// Runs the map's pairs of this shard; `log` is told each probe.
pub fn run_map(
    map: &CriticalMap,
    log: &mut dyn FnMut(&CriticalOptions, &Probe),
) -> Result<MapReport, StudyError> {
    let pairs = map.pairs();
    let mut keys = Vec::with_capacity(pairs.len());
    for o in &pairs {
        keys.push(pair_key(o)?);
    }
    let previous: Vec<PairRecord> = match &map.out {
        Some(p) => read_results(p)?,
        None => Vec::new(),
    };
    let (si, sn) = map.shard;
    let mut report = MapReport::default();
    for (index, (o, key)) in pairs.iter().zip(&keys).enumerate() {
        if index % sn != si {
            continue;
        }
        let id = pair_id(o);
        if let Some(r) = previous.iter().find(|r| r.id == id) {
            let out = map.out.as_deref().unwrap_or(Path::new(""));
            if r.key != *key {
                return Err(io(
                    out,
                    format!(
                        "holds a result for {id} made with other settings; use another --out, \
                         or delete the file to start over"
                    ),
                ));
            }
            report.results.push(r.result.clone());
            report.skipped += 1;
            continue;
        }
        let o = CriticalOptions {
            checkpoints: map.out.as_deref().map(checkpoint_dir),
            ..o.clone()
        };
        let r = match critical_twist(&o, &mut |p| log(&o, p)) {
            Err(StudyError::Interrupted) => {
                report.interrupted = true;
                return Ok(report);
            }
            r => r?,
        };
        if let Some(out) = &map.out {
            let line = PairRecord {
                pair: index,
                id,
                key: key.clone(),
                result: r,
            };
            append_result(out, &line)?;
            report.results.push(line.result);
        } else {
            report.results.push(r);
        }
        if o.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
        {
            report.interrupted = true;
            return Ok(report);
        }
    }
    Ok(report)
}

/// Joins the results files of a map's shards: every pair once (the first
/// record of a pair found twice), in pair order. A line that is not a
/// pair's record, or files with none, are refused ([`read_shards`]).
pub fn merge_map(inputs: &[PathBuf]) -> Result<Vec<PairRecord>, StudyError> {
    let mut all: Vec<PairRecord> = read_shards(inputs)?;
    all.sort_by_key(|r| r.pair);
    Ok(all)
}

/// The scene of one probe.
pub fn probe_scene(o: &CriticalOptions, tau_over_pi: f64) -> Result<Scene, StudyError> {
    let mut s = Scene::load(&o.scene)?;
    for a in &o.sets {
        s.set(a)?;
    }
    s.set(&format!("rod.curvature=[{}, 0.0]", o.kappa))?;
    s.set(&format!("fluid.viscosity={}", o.viscosity))?;
    s.set(&format!("rod.twist={}pi", clean_number(tau_over_pi)))?;
    Ok(s)
}

/// Runs one probe at τ = `tau_over_pi` π. With `o.checkpoints`, a probe
/// already finished is read back, and an interrupted one continues from its
/// checkpoint.
pub fn probe(o: &CriticalOptions, tau_over_pi: f64) -> Result<Probe, StudyError> {
    let scene = probe_scene(o, tau_over_pi)?.validate()?;
    let opts = RunOptions {
        until: o.until,
        interrupt: o.interrupt.clone(),
        ..Default::default()
    };
    let dir = o.checkpoints.as_deref();
    let done = dir.map(|d| d.join(format!("{}.probe.json", run_key(&scene, o.until))));
    if let Some(p) = done.as_ref().filter(|p| p.exists()) {
        let text = std::fs::read_to_string(p).map_err(|e| StudyError::Io {
            path: p.clone(),
            reason: crate::output::plain(&e),
        })?;
        // A probe file that does not read (cut short by a full disk, say)
        // is run again.
        if let Ok(probe) = serde_json::from_str::<Probe>(&text) {
            return Ok(probe);
        }
    }
    let every = Some(std::time::Duration::from_secs(60));
    let ((s, _), dt) = with_step_halving(&scene, |sc| run_resumable(sc, &opts, dir, every))?;
    if s.stopped_early.as_deref() == Some(crate::simulation::INTERRUPTED) {
        return Err(StudyError::Interrupted);
    }
    let probe = Probe {
        tau_over_pi,
        shape: s.shape.name().into(),
        contacts: s.contacts.len(),
        buckled: s.shape.is_buckled(),
        energy: s.energies.total(),
        elastic: s.energies.elastic.total(),
        time: s.time,
        time_step: match dt {
            TimeStep::Fixed(dt) => dt,
            _ => 0.0,
        },
        wall_seconds: s.wall_seconds,
    };
    if let Some(p) = &done {
        let text = serde_json::to_string(&probe).map_err(|e| io(p, e))?;
        std::fs::write(p, text).map_err(|e| StudyError::Io {
            path: p.clone(),
            reason: crate::output::plain(&e),
        })?;
    }
    Ok(probe)
}

/// Bisects τ in `[lo, hi]`; `log` is told each probe as it finishes.
pub fn critical_twist(
    o: &CriticalOptions,
    log: &mut dyn FnMut(&Probe),
) -> Result<CriticalResult, StudyError> {
    let bad = |flag: &str, v: f64, allowed: &str| StudyError::BadFlag {
        flag: flag.into(),
        value: format!("{v}"),
        allowed: allowed.into(),
    };
    if !(o.lo.is_finite() && o.hi.is_finite() && o.lo >= 0.0 && o.hi > o.lo) {
        return Err(bad("--hi", o.hi, "needs 0 <= --lo < --hi"));
    }
    if !(o.tol > 0.0) {
        return Err(bad("--tol", o.tol, "must be positive (in units of pi)"));
    }
    // Validate the settings once before spending time.
    probe_scene(o, o.lo)?.validate()?;
    let mut probes = Vec::new();
    let outcome = bisect(o.lo, o.hi, o.tol, &mut |t| {
        let p = probe(o, t)?;
        log(&p);
        let b = p.buckled;
        probes.push(p);
        Ok(b)
    })?;
    let (bracket, note) = match outcome {
        Bisection::Bracket(lo, hi) => (Some((lo, hi)), None),
        Bisection::BuckledAtLo => (
            None,
            Some(format!("already buckled at lo = {}pi (tau_c < lo)", o.lo)),
        ),
        Bisection::RelaxedAtHi => (
            None,
            Some(format!("still relaxed at hi = {}pi (tau_c > hi)", o.hi)),
        ),
    };
    Ok(CriticalResult {
        options: o.clone(),
        bracket,
        probes,
        note,
    })
}

/// How a bisection ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bisection {
    /// `lo` relaxed, `hi` buckled, `hi - lo <= tol`.
    Bracket(f64, f64),
    /// The first probe, at `lo`, buckled.
    BuckledAtLo,
    /// The second probe, at `hi`, relaxed.
    RelaxedAtHi,
}

/// The bisection rule of [`RULE`] on any probe: `buckles(τ/π)` runs a probe
/// and says whether it buckled. Probes `lo`, then `hi`, then midpoints,
/// keeping `lo` relaxed and `hi` buckled until `hi - lo <= tol`.
pub fn bisect(
    lo: f64,
    hi: f64,
    tol: f64,
    buckles: &mut dyn FnMut(f64) -> Result<bool, StudyError>,
) -> Result<Bisection, StudyError> {
    if buckles(lo)? {
        return Ok(Bisection::BuckledAtLo);
    }
    if !buckles(hi)? {
        return Ok(Bisection::RelaxedAtHi);
    }
    let (mut lo, mut hi) = (lo, hi);
    while hi - lo > tol * (1.0 + 1e-9) {
        let mid = 0.5 * (lo + hi);
        if buckles(mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(Bisection::Bracket(lo, hi))
}

/// The paper's Fig. 8 from critical-twist results: τc/π against μ (log),
/// a line of points a curvature κ (in the order first met).
pub fn plot_critical(results: &[CriticalResult]) -> Image {
    let mut kappas: Vec<f64> = Vec::new();
    for r in results {
        if !kappas.contains(&r.options.kappa) {
            kappas.push(r.options.kappa);
        }
    }
    let series: Vec<Series> = kappas
        .iter()
        .enumerate()
        .map(|(k, &kappa)| {
            let pts: Vec<(f64, f64)> = results
                .iter()
                .filter(|r| r.options.kappa == kappa)
                .filter_map(|r| r.tau_c().map(|t| (r.options.viscosity, t)))
                .collect();
            let (marker, color) = group_style(k);
            Series::from_points(format!("κ = {kappa}"), &pts)
                .marker(marker)
                .color(color)
        })
        .collect();
    let axes = Axes {
        title: "critical twist vs viscosity".into(),
        x_label: "viscosity μ (g/(cm s))".into(),
        y_label: "τc / π".into(),
        log_x: true,
        ..Axes::default()
    };
    plot_lines(&series, &axes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn probe(tau_over_pi: f64, buckled: bool) -> Probe {
        Probe {
            tau_over_pi,
            shape: if buckled { "loop" } else { "straight" }.into(),
            contacts: buckled as usize,
            buckled,
            energy: 1.0,
            elastic: 1.0,
            time: 20.0,
            time_step: 0.01,
            wall_seconds: 1.0,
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
        };
        assert_eq!(buckled_at_lo.upper_bound(), Some(0.25));
        assert_eq!(buckled_at_lo.tau_c(), None);
        let relaxed_at_hi = CriticalResult {
            options: options.clone(),
            bracket: None,
            probes: vec![probe(0.25, false), probe(5.0, false)],
            note: Some("still relaxed".into()),
        };
        assert_eq!(relaxed_at_hi.upper_bound(), None);
        let bracketed = CriticalResult {
            options,
            bracket: Some((3.0, 3.25)),
            probes: vec![probe(0.25, false), probe(5.0, true)],
            note: None,
        };
        assert_eq!(bracketed.upper_bound(), None);
        assert_eq!(bracketed.tau_c(), Some(3.125));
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
        let r = CriticalResult {
            options,
            bracket: Some((3.0, 3.25)),
            probes: vec![probe(2.0, false), probe(5.0, true)],
            note: None,
        };
        let line = PairRecord {
            pair: 3,
            id: pair_id(&r.options),
            key: "k".into(),
            result: r.clone(),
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
}
