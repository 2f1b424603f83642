//! The bisection of one (κ, μ) pair: its options, its result and the
//! record it is written as, the rule on any probe.

use super::{probe, probe_scene, Probe, DEPARTURE, RULE};
use crate::error::StudyError;
use crate::model::FluidModel;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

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
    if o.tol.is_nan() || o.tol <= 0.0 {
        return Err(bad("--tol", o.tol, "must be positive (in units of pi)"));
    }
    let least = smallest_tol(o.hi);
    if o.tol < least {
        return Err(StudyError::BadFlag {
            flag: "--tol".into(),
            value: format!("{:e}pi", o.tol),
            allowed: format!(
                "below what a probe resolves (its twist is written to {TWIST_RESOLUTION:e}pi); \
                 the smallest useful value is {least:e}pi"
            ),
        });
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
            // A stop request ends the bisection before its next probe,
            // one read back included.
            let flagged = o
                .interrupt
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed));
            if flagged || crate::interrupt::requested() {
                return Err(StudyError::Interrupted);
            }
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

/// The step in τ/π to which a probe's twist is written
/// ([`super::probe_scene`]): two twists closer than this are one probe.
pub const TWIST_RESOLUTION: f64 = 1e-9;

/// The smallest bracket width a bisection up to `hi` (units of π) can
/// reach with probes that differ: twice the step a probe resolves (that of
/// the written twist, or of `f64` near `hi` where that is coarser), so that
/// its last midpoint stands a resolved step from either end.
pub fn smallest_tol(hi: f64) -> f64 {
    2.0 * TWIST_RESOLUTION.max(4.0 * hi.abs() * f64::EPSILON)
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
        // A bracket too narrow for its numbers to split ends here, so the
        // loop ends whatever `tol` (a study refuses a `tol` below
        // [`smallest_tol`] before it starts).
        if mid <= lo || mid >= hi {
            break;
        }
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
