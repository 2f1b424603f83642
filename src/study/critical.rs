//! Critical twist by bisection on the intrinsic twist τ, in two readings
//! (docs/claims.md, "A critical twist").
//!
//! - **Contact**: a probe *buckles* when the final state of its run (at rest,
//!   or at the end time) has at least one self-contact site (shape loop,
//!   plectoneme or loop+plectoneme, docs/method.md §7); it *relaxes* when it
//!   ends straight, ring or helix.
//! - **Departure**: a probe *departs* from the helix of eq. 23 when its final
//!   elastic energy is above `departure` (default 2 %) of the energy of the
//!   straight, untwisted start against the same intrinsic strains,
//!   `E_ref = ½ L (a1 κ1² + a2 κ2² + a3 τ²)`. The eq. 23 helix (the straight
//!   rod for κ = 0) is the one state of zero elastic energy, so this reads
//!   "the final state is not the helix" and "the energy jumps" at once; a
//!   curved rod can leave the helix without touching itself.
//!
//! Assuming one transition in `[lo, hi]` for each reading, bisection keeps
//! `lo` relaxed and `hi` buckled until `hi - lo <= tol`; τc is reported as
//! the midpoint with bounds `[lo, hi]`. The departure reading is bisected
//! first, then the contact reading from the same bracket, every probe run
//! once (the two share the probes where their paths agree).

use crate::error::StudyError;
use crate::model::FluidModel;
#[cfg(test)]
use crate::render::LineStyle;
use crate::render::{group_style, plot_lines, Axes, Image, Marker, Series};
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
pub const RULE: &str = "contact reading: buckled = the final state (at rest, or at the end time) has >= 1 \
self-contact site (loop/plectoneme/loop+plectoneme); relaxed = straight, ring or helix. \
departure reading: departed = the final elastic energy is above `departure` of E_ref = L/2 (a1 k1^2 + a2 k2^2 + a3 tau^2), \
the energy of the straight untwisted start (the eq. 23 helix has none). \
Each reading's bisection keeps lo relaxed and hi buckled until hi - lo <= tol; tau_c = (lo + hi)/2 +- (hi - lo)/2. \
A probe the instability guard stops is rerun at half the time step (at most twice).";

/// The departure reading's default threshold: the final elastic energy as
/// a fraction of `E_ref` above which a probe has left the eq. 23 helix.
/// A relaxed probe at rest keeps only what the fluid cannot relax (the
/// seed's wavelengths shorter than the kernel, the reason R1 leaves the
/// noise out); a buckled one keeps the bend and twist of its loop. 2 % is
/// a stated choice between the two, not a fit (docs/claims.md, "A critical
/// twist").
pub const DEPARTURE: f64 = 0.02;

/// Which criterion a bisection follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reading {
    /// At least one self-contact site.
    Contact,
    /// The final elastic energy above `departure × E_ref`.
    Departure,
}

impl Reading {
    /// Lowercase name.
    pub fn name(&self) -> &'static str {
        match self {
            Reading::Contact => "contact",
            Reading::Departure => "departure",
        }
    }

    /// True when `p` counts as buckled in this reading.
    pub fn of(&self, p: &Probe) -> bool {
        match self {
            Reading::Contact => p.buckled,
            Reading::Departure => p.departed,
        }
    }
}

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
    /// The departure reading's threshold, a fraction of `E_ref`.
    pub departure: f64,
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
            departure: DEPARTURE,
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
    /// True when the probe buckled in the contact reading.
    pub buckled: bool,
    /// True when the probe departed from the eq. 23 helix (the departure
    /// reading; false in results written before ibrod kept it).
    #[serde(default)]
    pub departed: bool,
    /// `E_ref`, the elastic energy of the straight untwisted start against
    /// the intrinsic strains, g cm²/s² (0 in older results).
    #[serde(default)]
    pub reference_energy: f64,
    /// With a settle rule: whether the probe came to rest before its cap.
    #[serde(default)]
    pub settled: Option<bool>,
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
    /// For a probe cut off by its cap: the settle rule's forecast of the
    /// time it would come to rest at the last decay ratios, s (absent when
    /// it came to rest, when a quantity was not decaying, and in results
    /// written before ibrod kept it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projected_rest: Option<f64>,
}

/// The forecasts of rest of the probes cut off by their caps, as
/// `"at their last decay ratios at rest: 2.25pi by 1.3e4 s, …"`; `None`
/// when no probe has one.
fn forecasts<'a>(probes: impl IntoIterator<Item = &'a Probe>) -> Option<String> {
    let v: Vec<String> = probes
        .into_iter()
        .filter_map(|p| {
            p.projected_rest
                .map(|t| format!("{}pi by {t:.3e} s", clean_number(p.tau_over_pi)))
        })
        .collect();
    (!v.is_empty()).then(|| format!("at their last decay ratios at rest: {}", v.join(", ")))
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
    /// The departure reading's bracket `(lo, hi)` in units of π.
    pub departure: Option<(f64, f64)>,
    /// Why the departure bracket failed, if it did.
    pub departure_note: Option<String>,
}

impl CriticalResult {
    /// τc/π of the contact reading (midpoint of the bracket).
    pub fn tau_c(&self) -> Option<f64> {
        self.bracket.map(|(l, h)| 0.5 * (l + h))
    }

    /// τc/π of the departure reading.
    pub fn tau_c_departure(&self) -> Option<f64> {
        self.departure.map(|(l, h)| 0.5 * (l + h))
    }

    /// Probes that did not come to rest before their cap.
    pub fn unsettled(&self) -> usize {
        self.probes
            .iter()
            .filter(|p| p.settled == Some(false))
            .count()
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
        let fluid = engine(o);
        if fluid != FluidModel::default() {
            s += &format!("fluid           {fluid}\n");
        }
        s += &format!("rule            {RULE} (departure = {})\n", o.departure);
        s += "probe  tau/pi    shape            contacts  buckled  departed  E_el/E_ref  E_total       t_end     at rest  dt       wall s\n";
        for (i, p) in self.probes.iter().enumerate() {
            s += &format!(
                "{:>5}  {:<8.4}  {:<15}  {:>8}  {:<7}  {:<8}  {:<10.3e}  {:<12.5e}  {:<8.2}  {:<7}  {:<7}  {:.1}\n",
                i + 1,
                p.tau_over_pi,
                p.shape,
                p.contacts,
                if p.buckled { "yes" } else { "no" },
                if p.departed { "yes" } else { "no" },
                p.elastic / p.reference_energy,
                p.energy,
                p.time,
                match p.settled {
                    Some(true) => "yes",
                    Some(false) => "no",
                    None => "-",
                },
                p.time_step,
                p.wall_seconds
            );
        }
        for (name, bracket, note) in [
            ("contact", self.bracket, &self.note),
            ("departure", self.departure, &self.departure_note),
        ] {
            match (bracket, note) {
                (Some((l, h)), _) => {
                    s += &format!(
                        "tau_c/pi        {name:<9}  {:.4} (bounds {:.4} .. {:.4}, +-{:.4})\n",
                        0.5 * (l + h),
                        l,
                        h,
                        0.5 * (h - l)
                    )
                }
                (None, Some(n)) => s += &format!("tau_c/pi        {name:<9}  not bracketed: {n}\n"),
                (None, None) => {}
            }
        }
        let n = self.unsettled();
        if n > 0 {
            s += &format!(
                "not at rest     {n} of {} probes reached their cap before rest\n",
                self.probes.len()
            );
        }
        if let Some(f) = forecasts(&self.probes) {
            s += &format!("forecast        {f}\n");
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
    /// The departure threshold: the fraction of `E_ref` above which a final
    /// state is not the eq. 23 helix.
    #[serde(default)]
    pub departure: Option<f64>,
    /// τc/π in the departure reading (written for readers).
    #[serde(default)]
    pub tau_c_departure_over_pi: Option<f64>,
    /// The departure reading's bracket, units of π.
    #[serde(default)]
    pub departure_bounds_over_pi: Option<[f64; 2]>,
    /// Why the departure bracket failed, if it did.
    #[serde(default)]
    pub departure_note: Option<String>,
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
        let tau_c_departure_over_pi = r.tau_c_departure();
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
            departure: Some(o.departure),
            tau_c_departure_over_pi,
            departure_bounds_over_pi: r.departure.map(|(l, h)| [l, h]),
            departure_note: r.departure_note,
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
                departure: v.departure.unwrap_or(CriticalOptions::default().departure),
                ..Default::default()
            },
            bracket: v.bounds_over_pi.map(|[l, h]| (l, h)),
            probes: v.probes,
            note: v.note,
            departure: v.departure_bounds_over_pi.map(|[l, h]| (l, h)),
            departure_note: v.departure_note,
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
    /// A pair and its settings: a merge of maps made with different
    /// settings (engines, caps, schemes) keeps each.
    fn merge_id(&self) -> String {
        format!("{} {}", self.id, self.key)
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
    /// Where probes keep their checkpoints and results instead of
    /// `OUT.checkpoints/` (`--probes DIR`): maps, scans and validation rows
    /// that share it run a probe of the same scene and end time once.
    pub probes: Option<PathBuf>,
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
    /// Where the probes keep checkpoints and results: `--probes`, else
    /// `OUT.checkpoints/` beside the results file, else nowhere.
    pub fn probe_dir(&self) -> Option<PathBuf> {
        self.probes
            .clone()
            .or_else(|| self.out.as_deref().map(checkpoint_dir))
    }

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
        "{}-{:x}-{:x}-{:x}-{:x}",
        run_key(&scene, o.until),
        o.lo.to_bits(),
        o.hi.to_bits(),
        o.tol.to_bits(),
        o.departure.to_bits()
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
            checkpoints: map.probe_dir(),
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

/// A scan of the map's pairs over a list of twists (paper Fig. 5): one probe
/// at every τ of every pair, with both readings, instead of a bisection.
#[derive(Clone, Debug)]
pub struct ScanPoint {
    /// The pair's curvature κ, 1/cm.
    pub kappa: f64,
    /// The pair's viscosity μ, g/(cm s).
    pub viscosity: f64,
    /// The probe (its τ/π inside).
    pub probe: Probe,
}

/// One line of a scan's results file.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScanRecord {
    /// The point's index in the scan (pairs outer, τ inner).
    pub scan: usize,
    /// `kappa=…,viscosity=…,tau=…pi`.
    pub id: String,
    /// The settings the probe ran with ([`run_key`] and the departure).
    pub key: String,
    /// The pair's curvature κ, 1/cm.
    pub kappa: f64,
    /// The pair's viscosity μ, g/(cm s).
    pub viscosity: f64,
    /// The probe.
    pub probe: Probe,
}

impl ResultLine for ScanRecord {
    const WHAT: &'static str = "critical-twist scan point";
    fn id(&self) -> &str {
        &self.id
    }
    fn merge_id(&self) -> String {
        format!("{} {}", self.id, self.key)
    }
}

impl ScanPoint {
    fn record(&self, index: usize, key: &str) -> ScanRecord {
        ScanRecord {
            scan: index,
            id: scan_id(self.kappa, self.viscosity, self.probe.tau_over_pi),
            key: key.to_string(),
            kappa: self.kappa,
            viscosity: self.viscosity,
            probe: self.probe.clone(),
        }
    }
}

fn scan_id(kappa: f64, viscosity: f64, tau_over_pi: f64) -> String {
    format!(
        "kappa={kappa},viscosity={viscosity},tau={}pi",
        clean_number(tau_over_pi)
    )
}

/// What [`run_scan`] did.
#[derive(Clone, Debug, Default)]
pub struct ScanReport {
    /// This shard's points (read back or run), in order.
    pub points: Vec<ScanPoint>,
    /// Points read back from the results file.
    pub skipped: usize,
    /// True if interrupted before every point of the shard finished.
    pub interrupted: bool,
}

/// Probes every pair of `map` at every τ/π of `taus` (pairs outer, τ
/// inner), the shard `map.shard` taking the points with `index % N == I`;
/// points already in the results file with the same settings are read
/// back, finished ones appended.
pub fn run_scan(
    map: &CriticalMap,
    taus: &[f64],
    log: &mut dyn FnMut(&ScanPoint),
) -> Result<ScanReport, StudyError> {
    let previous = match &map.out {
        Some(p) => read_results(p)?,
        None => Vec::new(),
    };
    let (si, sn) = map.shard;
    let mut report = ScanReport::default();
    let mut index = 0;
    for pair in map.pairs() {
        for &t in taus {
            let this = index;
            index += 1;
            if this % sn != si {
                continue;
            }
            let scene = probe_scene(&pair, t)?.validate()?;
            let key = format!(
                "{}-{:x}",
                run_key(&scene, pair.until),
                pair.departure.to_bits()
            );
            let id = scan_id(pair.kappa, pair.viscosity, t);
            if let Some(r) = previous.iter().find(|r: &&ScanRecord| r.id == id) {
                if r.key != key {
                    let out = map.out.as_deref().unwrap_or(Path::new(""));
                    return Err(io(
                        out,
                        format!(
                            "holds a result for {id} made with other settings; use another --out, \
                             or delete the file to start over"
                        ),
                    ));
                }
                report.points.push(ScanPoint {
                    kappa: r.kappa,
                    viscosity: r.viscosity,
                    probe: r.probe.clone(),
                });
                report.skipped += 1;
                continue;
            }
            let o = CriticalOptions {
                checkpoints: map.probe_dir(),
                ..pair.clone()
            };
            let p = match probe(&o, t) {
                Err(StudyError::Interrupted) => {
                    report.interrupted = true;
                    return Ok(report);
                }
                r => r?,
            };
            let point = ScanPoint {
                kappa: pair.kappa,
                viscosity: pair.viscosity,
                probe: p,
            };
            log(&point);
            if let Some(out) = &map.out {
                crate::study::results::append_result(out, &point.record(this, &key))?;
            }
            report.points.push(point);
        }
    }
    Ok(report)
}

/// Joins the results files of a scan's shards: every point and settings
/// once, in order; the records written out are a scan's results file of
/// their own. Files whose first line is not a scan point (a bisection's
/// results) give no points, for [`merge_map`] to read.
pub fn merge_scan(inputs: &[PathBuf]) -> Result<Vec<ScanRecord>, StudyError> {
    let first_line_is_scan = |p: &PathBuf| {
        std::fs::read_to_string(p)
            .ok()
            .and_then(|t| {
                let line = t.lines().next()?.to_string();
                serde_json::from_str::<serde_json::Value>(&line).ok()
            })
            .is_some_and(|v| v.get("scan").is_some())
    };
    if !inputs.first().is_some_and(first_line_is_scan) {
        return Ok(Vec::new());
    }
    let mut all: Vec<ScanRecord> = read_shards(inputs)?;
    all.sort_by_key(|r| r.scan);
    Ok(all)
}

impl ScanRecord {
    /// The point of the scan this line records.
    pub fn point(&self) -> ScanPoint {
        ScanPoint {
            kappa: self.kappa,
            viscosity: self.viscosity,
            probe: self.probe.clone(),
        }
    }
}

/// The table of a scan: for each pair, every τ with its shape, the final
/// elastic energy and its ratio to `E_ref`, both readings and whether the
/// probe came to rest; a jump (from one τ to the next the energy more than
/// doubles and lands on a probe that left the helix by the departure
/// reading, so that the tiny residues of relaxed probes do not count) is
/// marked, and each reading's first buckled τ is named.
pub fn scan_text(points: &[ScanPoint]) -> String {
    let mut s = String::from(
        "kappa  mu      tau/pi   shape            sites  E_elastic     E/E_ref     contact  departed  at rest  t_end     jump\n",
    );
    let mut pairs: Vec<(f64, f64)> = Vec::new();
    for p in points {
        if !pairs.contains(&(p.kappa, p.viscosity)) {
            pairs.push((p.kappa, p.viscosity));
        }
    }
    let mut firsts = Vec::new();
    for (k, mu) in pairs {
        let mut row: Vec<&ScanPoint> = points
            .iter()
            .filter(|p| p.kappa == k && p.viscosity == mu)
            .collect();
        row.sort_by(|a, b| a.probe.tau_over_pi.total_cmp(&b.probe.tau_over_pi));
        let mut previous: Option<f64> = None;
        for p in &row {
            let q = &p.probe;
            let jump = previous.is_some_and(|e| q.departed && q.elastic > 2.0 * e);
            previous = Some(q.elastic);
            s += &format!(
                "{:<5}  {:<6}  {:<7.4}  {:<15}  {:>5}  {:<12.5e}  {:<10.3e}  {:<7}  {:<8}  {:<7}  {:<8.1}  {}\n",
                k,
                mu,
                q.tau_over_pi,
                q.shape,
                q.contacts,
                q.elastic,
                q.elastic / q.reference_energy,
                if q.buckled { "yes" } else { "no" },
                if q.departed { "yes" } else { "no" },
                match q.settled {
                    Some(true) => "yes",
                    Some(false) => "no",
                    None => "-",
                },
                q.time,
                if jump { "<- jump" } else { "" }
            );
        }
        let first = |r: Reading| {
            row.iter()
                .find(|p| r.of(&p.probe))
                .map(|p| format!("{}pi", clean_number(p.probe.tau_over_pi)))
                .unwrap_or_else(|| "none".into())
        };
        firsts.push(format!(
            "kappa = {k}, mu = {mu}: first departed at {}, first contact at {}",
            first(Reading::Departure),
            first(Reading::Contact)
        ));
        if let Some(f) = forecasts(row.iter().map(|p| &p.probe)) {
            firsts.push(format!("kappa = {k}, mu = {mu}: cut off by the cap, {f}"));
        }
    }
    for f in firsts {
        s += &f;
        s.push('\n');
    }
    s
}

/// The paper's Fig. 5 from a scan: the final elastic energy against τ/π, a
/// line a curvature κ (the first viscosity met for each), with the probes
/// that touch themselves marked by a second, larger marker.
pub fn plot_scan(points: &[ScanPoint], log_y: bool) -> Image {
    let mut kappas: Vec<f64> = Vec::new();
    for p in points {
        if !kappas.contains(&p.kappa) {
            kappas.push(p.kappa);
        }
    }
    let mut series = Vec::new();
    for (k, &kappa) in kappas.iter().enumerate() {
        let mut pts: Vec<(f64, f64, bool)> = points
            .iter()
            .filter(|p| p.kappa == kappa)
            .map(|p| (p.probe.tau_over_pi, p.probe.elastic, p.probe.buckled))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (marker, color) = group_style(k);
        let line: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
        series.push(
            Series::from_points(format!("κ = {kappa}"), &line)
                .marker(marker)
                .color(color),
        );
        let touching: Vec<(f64, f64)> = pts.iter().filter(|p| p.2).map(|p| (p.0, p.1)).collect();
        if !touching.is_empty() {
            series.push(
                Series::from_points(String::new(), &touching)
                    .scatter(crate::render::Marker::Cross)
                    .color(color),
            );
        }
    }
    let axes = Axes {
        title: "elastic energy at rest vs twist (x: self-contact)".into(),
        x_label: "τ / π".into(),
        y_label: "E_elastic (g cm²/s²)".into(),
        log_y,
        ..Axes::default()
    };
    plot_lines(&series, &axes)
}

/// Joins the results files of a map's shards, or of maps made with other
/// settings: every pair and settings once (the first record found twice),
/// ordered by κ, then μ, then the files' order. A line that is not a
/// pair's record, or files with none, are refused ([`read_shards`]).
pub fn merge_map(inputs: &[PathBuf]) -> Result<Vec<PairRecord>, StudyError> {
    let mut all: Vec<PairRecord> = read_shards(inputs)?;
    // κ, then μ; the files' order for the same pair.
    all.sort_by(|a, b| {
        let (a, b) = (&a.result.options, &b.result.options);
        a.kappa
            .total_cmp(&b.kappa)
            .then(a.viscosity.total_cmp(&b.viscosity))
    });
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

impl Probe {
    /// The probe as JSON (its serde record).
    pub fn json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    /// A probe read back from [`Probe::json`].
    pub fn from_json(v: &serde_json::Value) -> Option<Probe> {
        serde_json::from_value(v.clone()).ok()
    }
}

/// `E_ref = ½ L (a1 κ1² + a2 κ2² + a3 τ²)`: the elastic energy of the
/// straight, untwisted rod against the scene's intrinsic strains (the start
/// of a probe, without its seed), g cm²/s².
pub fn reference_energy(scene: &crate::scene::ValidScene) -> f64 {
    straight_energy(&scene.model.material, scene.model.geometry.length)
}

/// `E_ref` of a rod of `material` and rest length `length`:
/// `½ L (a1 κ1² + a2 κ2² + a3 τ²)`.
pub fn straight_energy(material: &crate::rod::RodMaterial, length: f64) -> f64 {
    let k = material.intrinsic;
    0.5 * length
        * (material.bending_modulus[0] * k.x * k.x
            + material.bending_modulus[1] * k.y * k.y
            + material.twist_modulus * k.z * k.z)
}

/// The departure reading of one final state: true when its elastic energy
/// `elastic` is above `departure` of `reference` (`E_ref`), i.e. the rod is
/// not the eq. 23 helix, whose elastic energy is zero.
pub fn departs(elastic: f64, reference: f64, departure: f64) -> bool {
    elastic > departure * reference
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
    let reference_energy = reference_energy(&scene);
    let elastic = s.energies.elastic.total();
    let probe = Probe {
        tau_over_pi,
        shape: s.shape.name().into(),
        contacts: s.contacts.len(),
        buckled: s.shape.is_buckled(),
        departed: departs(elastic, reference_energy, o.departure),
        reference_energy,
        settled: s.settled,
        energy: s.energies.total(),
        elastic,
        time: s.time,
        time_step: match dt {
            TimeStep::Fixed(dt) => dt,
            _ => 0.0,
        },
        wall_seconds: s.wall_seconds,
        projected_rest: match s.settled {
            Some(false) => s.settle_report.as_ref().and_then(|r| r.projected_rest),
            _ => None,
        },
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
    if !(o.departure > 0.0 && o.departure.is_finite()) {
        return Err(bad(
            "--departure",
            o.departure,
            "must be a positive fraction of E_ref",
        ));
    }
    // Validate the settings once before spending time.
    probe_scene(o, o.lo)?.validate()?;
    let mut probes: Vec<Probe> = Vec::new();
    let mut outcomes = Vec::new();
    // The departure reading first, then contact; a τ probed once is not
    // run again.
    for reading in [Reading::Departure, Reading::Contact] {
        let outcome = bisect(o.lo, o.hi, o.tol, &mut |t| {
            if let Some(p) = probes.iter().find(|p| p.tau_over_pi == t) {
                return Ok(reading.of(p));
            }
            let p = probe(o, t)?;
            log(&p);
            let b = reading.of(&p);
            probes.push(p);
            Ok(b)
        })?;
        outcomes.push(outcome);
    }
    let read = |outcome: Bisection| match outcome {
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
    let (departure, departure_note) = read(outcomes[0]);
    let (bracket, note) = read(outcomes[1]);
    Ok(CriticalResult {
        options: o.clone(),
        bracket,
        probes,
        note,
        departure,
        departure_note,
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

/// The fluid engine a result's probes ran with (`fluid.model`: the
/// scene's, after the result's overrides); `navier-stokes` when the scene
/// no longer loads.
pub fn engine(o: &CriticalOptions) -> FluidModel {
    probe_scene(o, o.lo)
        .and_then(|s| s.validate().map_err(StudyError::from))
        .map(|v| v.model.fluid_model)
        .unwrap_or_default()
}

/// The paper's Fig. 8 from critical-twist results: τc/π against μ (log),
/// a line of points a curvature κ (in the order first met) for each fluid
/// engine, the contact reading. The grid's lines are solid and the
/// creeping-flow engine's dashed, in the same colour for the same κ; where
/// the departure reading of a pair differs from its contact reading it is
/// drawn beside it as a cross of that colour.
pub fn plot_critical(results: &[CriticalResult]) -> Image {
    let axes = Axes {
        title: "critical twist vs viscosity".into(),
        x_label: "viscosity μ (g/(cm s))".into(),
        y_label: "τc / π".into(),
        log_x: true,
        ..Axes::default()
    };
    plot_lines(&critical_series(results), &axes)
}

/// The series of [`plot_critical`].
pub fn critical_series(results: &[CriticalResult]) -> Vec<Series> {
    let mut kappas: Vec<f64> = Vec::new();
    let mut engines: Vec<FluidModel> = Vec::new();
    let tagged: Vec<(&CriticalResult, FluidModel)> =
        results.iter().map(|r| (r, engine(&r.options))).collect();
    for (r, e) in &tagged {
        if !kappas.contains(&r.options.kappa) {
            kappas.push(r.options.kappa);
        }
        if !engines.contains(e) {
            engines.push(*e);
        }
    }
    let mut series = Vec::new();
    for (k, &kappa) in kappas.iter().enumerate() {
        let (marker, color) = group_style(k);
        for &e in &engines {
            let mine: Vec<&CriticalResult> = tagged
                .iter()
                .filter(|(r, en)| r.options.kappa == kappa && *en == e)
                .map(|(r, _)| *r)
                .collect();
            if mine.is_empty() {
                continue;
            }
            let label = if engines.len() > 1 && e == FluidModel::Stokes {
                format!("κ = {kappa}, Stokes")
            } else {
                format!("κ = {kappa}")
            };
            let pts: Vec<(f64, f64)> = mine
                .iter()
                .filter_map(|r| r.tau_c().map(|t| (r.options.viscosity, t)))
                .collect();
            let mut line = Series::from_points(label, &pts).marker(marker).color(color);
            if e == FluidModel::Stokes {
                line = line.dashed();
            }
            series.push(line);
            let apart: Vec<(f64, f64)> = mine
                .iter()
                .filter_map(|r| match (r.tau_c_departure(), r.tau_c()) {
                    (Some(d), Some(c)) if (d - c).abs() > 1e-9 => Some((r.options.viscosity, d)),
                    (Some(d), None) => Some((r.options.viscosity, d)),
                    _ => None,
                })
                .collect();
            if !apart.is_empty() {
                series.push(
                    Series::from_points(format!("κ = {kappa}, departure"), &apart)
                        .scatter(Marker::Cross)
                        .color(color),
                );
            }
        }
    }
    series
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
            departed: buckled,
            reference_energy: 10.0,
            settled: Some(true),
            energy: 1.0,
            elastic: 1.0,
            time: 20.0,
            time_step: 0.01,
            wall_seconds: 1.0,
            projected_rest: None,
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

    /// A result bisected to `bracket` by the contact reading alone.
    fn bisected(
        options: CriticalOptions,
        bracket: Option<(f64, f64)>,
        probes: Vec<Probe>,
    ) -> CriticalResult {
        CriticalResult {
            options,
            bracket,
            probes,
            note: None,
            departure: None,
            departure_note: None,
        }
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
            departure: None,
            departure_note: None,
        };
        assert_eq!(buckled_at_lo.upper_bound(), Some(0.25));
        assert_eq!(buckled_at_lo.tau_c(), None);
        let relaxed_at_hi = CriticalResult {
            options: options.clone(),
            bracket: None,
            probes: vec![probe(0.25, false), probe(5.0, false)],
            note: Some("still relaxed".into()),
            departure: None,
            departure_note: None,
        };
        assert_eq!(relaxed_at_hi.upper_bound(), None);
        let bracketed = CriticalResult {
            options,
            bracket: Some((3.0, 3.25)),
            probes: vec![probe(0.25, false), probe(5.0, true)],
            note: None,
            departure: Some((2.5, 2.75)),
            departure_note: None,
        };
        assert_eq!(bracketed.upper_bound(), None);
        assert_eq!(bracketed.tau_c(), Some(3.125));
    }

    #[test]
    fn a_scan_marks_the_jump_of_a_buckle_and_not_the_residues_of_relaxed_probes() {
        // E_ref = 10: relaxed residues 0.004 -> 0.02 -> 0.09 (fivefold and
        // fourfold rises, all below the departure threshold, 0.2 = 2 % of
        // E_ref), then a buckle at 3.5π (0.25: a rise of only 1.6 % of
        // E_ref, onto a departed probe) and a second doubling at 4π (1.5).
        let point = |tau: f64, elastic: f64| ScanPoint {
            kappa: 0.0,
            viscosity: 0.01,
            probe: Probe {
                elastic,
                ..probe(tau, elastic > 0.2)
            },
        };
        let points = [
            point(2.0, 0.004),
            point(2.5, 0.02),
            point(3.0, 0.09),
            point(3.5, 0.25),
            point(4.0, 1.5),
        ];
        let text = scan_text(&points);
        let jumps: Vec<&str> = text
            .lines()
            .filter(|l| l.ends_with("<- jump"))
            .map(|l| l.split_whitespace().nth(2).unwrap())
            .collect();
        assert_eq!(jumps, ["3.5000", "4.0000"], "{text}");
        assert!(
            text.contains("first departed at 3.5pi, first contact at 3.5pi"),
            "{text}"
        );
    }

    #[test]
    fn fig8_draws_a_line_per_curvature_and_engine_and_the_departure_where_it_differs() {
        let result =
            |kappa: f64, mu: f64, stokes: bool, contact: f64, departure: f64| CriticalResult {
                options: CriticalOptions {
                    kappa,
                    viscosity: mu,
                    sets: if stokes {
                        vec!["fluid.model=stokes".into(), "time.step=auto".into()]
                    } else {
                        Vec::new()
                    },
                    ..CriticalOptions::default()
                },
                bracket: Some((contact - 0.0625, contact + 0.0625)),
                probes: Vec::new(),
                note: None,
                departure: Some((departure - 0.0625, departure + 0.0625)),
                departure_note: None,
            };
        let results = [
            result(0.0, 0.01, false, 3.8, 3.8),
            result(0.0, 10.0, false, 3.4, 3.4),
            result(1.5, 0.01, false, 3.7, 2.9),
            result(0.0, 10.0, true, 3.5625, 3.5625),
            result(0.0, 100.0, true, 3.5625, 3.5625),
        ];
        assert_eq!(engine(&results[3].options), FluidModel::Stokes);
        assert_eq!(engine(&results[0].options), FluidModel::NavierStokes);
        let series = critical_series(&results);
        let labels: Vec<&str> = series.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(
            labels,
            ["κ = 0", "κ = 0, Stokes", "κ = 1.5", "κ = 1.5, departure"]
        );
        assert_eq!(series[0].x, [0.01, 10.0]);
        assert_eq!(series[1].x, [10.0, 100.0]);
        assert_eq!(series[1].y, [3.5625, 3.5625]);
        assert_eq!(series[1].line, LineStyle::Dashed);
        assert_eq!(series[0].line, LineStyle::Solid);
        assert_eq!(series[3].y.len(), 1);
        assert!((series[3].y[0] - 2.9).abs() < 1e-12);
        // One engine alone: no engine in the labels.
        let alone = critical_series(&results[3..]);
        assert_eq!(alone[0].label, "κ = 0");
    }

    #[test]
    fn a_merge_keeps_a_pair_once_per_settings_and_orders_by_kappa_then_mu() {
        let line = |kappa: f64, viscosity: f64, key: &str, tau_c: f64| {
            let options = CriticalOptions {
                kappa,
                viscosity,
                ..CriticalOptions::default()
            };
            let r = bisected(
                options,
                Some((tau_c - 0.25, tau_c + 0.25)),
                vec![probe(2.0, false), probe(5.0, true)],
            );
            let rec = PairRecord {
                pair: 0,
                id: pair_id(&r.options),
                key: key.into(),
                result: r,
            };
            serde_json::to_string(&rec).unwrap() + "\n"
        };
        let dir = std::env::temp_dir().join(format!("ibrod-merge-map-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (grid, stokes) = (dir.join("grid.jsonl"), dir.join("stokes.jsonl"));
        // The grid's shard: κ = 1.5 before κ = 0; the creeping-flow map has
        // the same κ = 0, μ = 10 pair with other settings, and a copy of
        // the grid's line (a shard merged twice).
        std::fs::write(
            &grid,
            line(1.5, 10.0, "g", 2.25) + &line(0.0, 10.0, "g", 2.5),
        )
        .unwrap();
        std::fs::write(
            &stokes,
            line(0.0, 10.0, "s", 3.5) + &line(0.0, 10.0, "g", 2.5),
        )
        .unwrap();
        let merged = merge_map(&[grid, stokes]).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let got: Vec<(f64, &str, Option<f64>)> = merged
            .iter()
            .map(|r| (r.result.options.kappa, r.key.as_str(), r.result.tau_c()))
            .collect();
        assert_eq!(
            got,
            [
                (0.0, "g", Some(2.5)),
                (0.0, "s", Some(3.5)),
                (1.5, "g", Some(2.25))
            ]
        );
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
        let r = bisected(
            options,
            Some((3.0, 3.25)),
            vec![probe(2.0, false), probe(5.0, true)],
        );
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
            "departure",
            "tau_c_departure_over_pi",
            "departure_bounds_over_pi",
            "departure_note",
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

    /// The rod of 241 points over 6 cm whose discrete strains are `omega(k)`
    /// on segment `k` (triads turning about the body axis `Ω` by `|Ω| ds`).
    fn rod_with_strains(omega: impl Fn(usize) -> glam::DVec3) -> crate::rod::Rod {
        use glam::{DMat3, DVec3};
        let (m, ds) = (241, 0.025);
        let mut positions = vec![DVec3::ZERO];
        let mut triads = vec![DMat3::IDENTITY];
        for k in 0..m - 1 {
            let w = omega(k);
            let turn = if w.length() > 0.0 {
                DMat3::from_axis_angle(w.normalize(), w.length() * ds)
            } else {
                DMat3::IDENTITY
            };
            let next = triads[k] * turn;
            let mid = crate::rod::loads::midpoint_triad(&triads[k], &next);
            positions.push(positions[k] + ds * mid.z_axis);
            triads.push(next);
        }
        crate::rod::Rod {
            spacing: ds,
            closed: false,
            positions,
            triads,
        }
    }

    #[test]
    fn the_departure_reading_tells_the_eq23_helix_from_a_rod_that_left_it() {
        use crate::rod::{energy::elastic_energy, RodLoads, RodMaterial};
        use glam::DVec3;
        // Fig. 4's rod: κ = 1.5, τ = 2.5π, L = 6 cm.
        let (kappa, tau) = (1.5, 2.5 * std::f64::consts::PI);
        let material = RodMaterial {
            intrinsic: DVec3::new(kappa, 0.0, tau),
            ..RodMaterial::default()
        };
        let e_ref = straight_energy(&material, 6.0);
        let ratio = |rod: &crate::rod::Rod| {
            let mut loads = RodLoads::for_rod(rod);
            loads.compute(rod, &material);
            elastic_energy(&loads, &material, rod.spacing).total() / e_ref
        };
        let read = |rod: &crate::rod::Rod| departs(ratio(rod) * e_ref, e_ref, DEPARTURE);
        // The eq. 23 helix: its radius and pitch are κ/(κ²+τ²), τ/(κ²+τ²),
        // its energy the discretization's round-off of zero.
        let helix = rod_with_strains(|_| DVec3::new(kappa, 0.0, tau));
        let fit = crate::diagnostics::fit_helix(&helix.positions).expect("a helix");
        let k2 = kappa * kappa + tau * tau;
        assert!((fit.radius / (kappa / k2) - 1.0).abs() < 1e-2, "{fit:?}");
        assert!(
            (fit.rise_per_radian / (tau / k2) - 1.0).abs() < 1e-2,
            "{fit:?}"
        );
        assert!(ratio(&helix) < 1e-3, "{}", ratio(&helix));
        assert!(!read(&helix));
        // The straight, untwisted start: E = E_ref.
        let straight = rod_with_strains(|_| DVec3::ZERO);
        assert!((ratio(&straight) - 1.0).abs() < 1e-9);
        assert!(read(&straight));
        // The helix with its middle third bent 3 /cm more, as a rod that
        // has begun to loop: no contact, but not the helix either.
        let kinked = rod_with_strains(|k| {
            let extra = if (80..160).contains(&k) { 3.0 } else { 0.0 };
            DVec3::new(kappa + extra, 0.0, tau)
        });
        assert!(ratio(&kinked) > 2.0 * DEPARTURE, "{}", ratio(&kinked));
        assert!(read(&kinked));
        // A rigid motion changes nothing.
        let mut moved = helix.clone();
        moved.transform(
            glam::DQuat::from_rotation_y(0.7),
            DVec3::new(1.0, 2.0, -3.0),
        );
        assert!(!read(&moved));
    }

    #[test]
    fn a_probe_cut_off_by_its_cap_carries_its_forecast_into_the_tables_and_older_records_read_without_it(
    ) {
        let capped = |tau: f64, forecast: Option<f64>| ScanPoint {
            kappa: 1.5,
            viscosity: 10.0,
            probe: Probe {
                settled: Some(false),
                projected_rest: forecast,
                ..probe(tau, false)
            },
        };
        let text = scan_text(&[capped(2.25, Some(12345.0)), capped(2.5, None)]);
        let line = text
            .lines()
            .find(|l| l.contains("cut off by the cap"))
            .unwrap_or_else(|| panic!("no forecast line in\n{text}"));
        assert!(line.ends_with("at rest: 2.25pi by 1.234e4 s"), "{line}");
        // Without a forecast the table is what it was.
        let plain = scan_text(&[capped(2.25, None)]);
        assert!(!plain.contains("cut off"), "{plain}");
        // A probe without a forecast is written as before, and a record
        // written before the field existed reads back with none.
        let old = serde_json::to_string(&probe(2.0, false)).unwrap();
        assert!(!old.contains("projected_rest"), "{old}");
        let back: Probe = serde_json::from_str(&old).unwrap();
        assert_eq!(back.projected_rest, None);
        let with = serde_json::to_string(&capped(2.25, Some(5.0)).probe).unwrap();
        let back: Probe = serde_json::from_str(&with).unwrap();
        assert_eq!(back.projected_rest, Some(5.0));
    }
}
