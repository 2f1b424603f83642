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
use crate::study::sweep::clean_number;
use crate::study::sweep::{checkpoint_dir, read_results};
use crate::time_step::TimeStep;
use serde_json::{json, Value};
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

/// One run of the bisection.
#[derive(Clone, Debug)]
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

/// The bisection's outcome.
#[derive(Clone, Debug)]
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

    /// The result as JSON.
    pub fn json(&self) -> Value {
        let o = &self.options;
        json!({
            "kappa": o.kappa, "viscosity": o.viscosity, "scene": o.scene,
            "lo": o.lo, "hi": o.hi, "tol": o.tol, "sets": o.sets, "rule": RULE,
            "tau_c_over_pi": self.tau_c(),
            "bounds_over_pi": self.bracket.map(|(l, h)| [l, h]),
            "until": o.until,
            "note": self.note,
            "probes": self.probes.iter().map(Probe::json).collect::<Vec<_>>(),
        })
    }

    /// A result read back from [`CriticalResult::json`].
    pub fn from_json(v: &Value) -> Option<CriticalResult> {
        let options = CriticalOptions {
            scene: v["scene"].as_str()?.to_string(),
            kappa: v["kappa"].as_f64()?,
            viscosity: v["viscosity"].as_f64()?,
            lo: v["lo"].as_f64()?,
            hi: v["hi"].as_f64()?,
            tol: v["tol"].as_f64()?,
            sets: v["sets"]
                .as_array()?
                .iter()
                .filter_map(|s| s.as_str().map(String::from))
                .collect(),
            until: v["until"].as_f64(),
            ..Default::default()
        };
        let bracket = match v["bounds_over_pi"].as_array() {
            Some(b) if b.len() == 2 => Some((b[0].as_f64()?, b[1].as_f64()?)),
            _ => None,
        };
        let probes = v["probes"]
            .as_array()?
            .iter()
            .map(Probe::from_json)
            .collect::<Option<Vec<_>>>()?;
        Some(CriticalResult {
            options,
            bracket,
            probes,
            note: v["note"].as_str().map(String::from),
        })
    }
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
    let previous = match &map.out {
        Some(p) => read_results(p)?,
        None => Vec::new(),
    };
    let (si, sn) = map.shard;
    let mut report = MapReport::default();
    for (index, (o, key)) in pairs.iter().zip(&keys).enumerate() {
        if index % sn != si {
            continue;
        }
        let id = format!("kappa={},viscosity={}", o.kappa, o.viscosity);
        if let Some(r) = previous.iter().find(|r| r["id"].as_str() == Some(&id)) {
            let out = map.out.as_deref().unwrap_or(Path::new(""));
            if r["key"].as_str() != Some(key) {
                return Err(io(
                    out,
                    format!(
                        "holds a result for {id} made with other settings; use another --out, \
                         or delete the file to start over"
                    ),
                ));
            }
            if let Some(res) = CriticalResult::from_json(&r["result"]) {
                report.results.push(res);
                report.skipped += 1;
                continue;
            }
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
            let line = json!({"pair": index, "id": id, "key": key, "result": r.json()});
            crate::study::sweep::append_result(out, &line)?;
        }
        report.results.push(r);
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
/// record of a pair found twice), in pair order.
pub fn merge_map(inputs: &[PathBuf]) -> Result<Vec<CriticalResult>, StudyError> {
    let mut all = Vec::new();
    for r in crate::study::sweep::read_shards(inputs)? {
        let id = r["id"].as_str().unwrap_or_default();
        let res = CriticalResult::from_json(&r["result"]).ok_or_else(|| {
            io(
                inputs.first().map(|p| p.as_path()).unwrap_or(Path::new("")),
                format!("unreadable result for {id}"),
            )
        })?;
        all.push((r["pair"].as_u64().unwrap_or(u64::MAX), res));
    }
    all.sort_by_key(|(pair, _)| *pair);
    Ok(all.into_iter().map(|(_, r)| r).collect())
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

impl Probe {
    fn json(&self) -> Value {
        json!({
            "tau_over_pi": self.tau_over_pi, "shape": self.shape, "contacts": self.contacts,
            "buckled": self.buckled, "energy": self.energy, "elastic": self.elastic,
            "time": self.time, "time_step": self.time_step,
            "wall_seconds": self.wall_seconds})
    }

    fn from_json(v: &Value) -> Option<Probe> {
        Some(Probe {
            tau_over_pi: v["tau_over_pi"].as_f64()?,
            shape: v["shape"].as_str()?.to_string(),
            contacts: v["contacts"].as_u64()? as usize,
            buckled: v["buckled"].as_bool()?,
            energy: v["energy"].as_f64()?,
            elastic: v["elastic"].as_f64()?,
            time: v["time"].as_f64()?,
            time_step: v["time_step"].as_f64()?,
            wall_seconds: v["wall_seconds"].as_f64()?,
        })
    }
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
        if let Some(probe) = serde_json::from_str(&text)
            .ok()
            .as_ref()
            .and_then(Probe::from_json)
        {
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
        std::fs::write(p, probe.json().to_string()).map_err(|e| StudyError::Io {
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
}
