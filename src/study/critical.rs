//! Critical twist by bisection on the intrinsic twist τ.
//!
//! Rule: a probe *buckles* when the final state of its run (at the scene's
//! end time) has at least one self-contact site (shape loop, plectoneme or
//! loop+plectoneme, method.md §7); it *relaxes* when it ends straight, ring or
//! helix. Assuming one transition in `[lo, hi]`, bisection keeps `lo` relaxed
//! and `hi` buckled until `hi - lo <= tol`; τc is reported as the midpoint
//! with bounds `[lo, hi]`.

use crate::error::StudyError;
use crate::scene::Scene;
use crate::simulation::TimeStep;
use crate::study::sweep::clean_number;
use crate::study::{run_scene, with_step_halving, RunOptions};
use serde_json::{json, Value};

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
            "note": self.note,
            "probes": self.probes.iter().map(|p| json!({
                "tau_over_pi": p.tau_over_pi, "shape": p.shape, "contacts": p.contacts,
                "buckled": p.buckled, "energy": p.energy, "elastic": p.elastic,
                "time": p.time, "time_step": p.time_step,
                "wall_seconds": p.wall_seconds})).collect::<Vec<_>>(),
        })
    }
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

/// Runs one probe at τ = `tau_over_pi` π.
pub fn probe(o: &CriticalOptions, tau_over_pi: f64) -> Result<Probe, StudyError> {
    let scene = probe_scene(o, tau_over_pi)?.validate()?;
    let opts = RunOptions {
        until: o.until,
        ..Default::default()
    };
    let ((s, _), dt) = with_step_halving(&scene, |sc| run_scene(sc, &opts, None))?;
    Ok(Probe {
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
    })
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
    let mut run = |t: f64, probes: &mut Vec<Probe>| -> Result<bool, StudyError> {
        let p = probe(o, t)?;
        log(&p);
        let b = p.buckled;
        probes.push(p);
        Ok(b)
    };
    let mut result = CriticalResult {
        options: o.clone(),
        bracket: None,
        probes: Vec::new(),
        note: None,
    };
    if run(o.lo, &mut probes)? {
        result.note = Some(format!("already buckled at lo = {}pi (tau_c < lo)", o.lo));
        result.probes = probes;
        return Ok(result);
    }
    if !run(o.hi, &mut probes)? {
        result.note = Some(format!("still relaxed at hi = {}pi (tau_c > hi)", o.hi));
        result.probes = probes;
        return Ok(result);
    }
    let (mut lo, mut hi) = (o.lo, o.hi);
    while hi - lo > o.tol * (1.0 + 1e-9) {
        let mid = 0.5 * (lo + hi);
        if run(mid, &mut probes)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    result.bracket = Some((lo, hi));
    result.probes = probes;
    Ok(result)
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
