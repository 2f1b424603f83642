//! `ibrod stability`: the largest stable time step measured by bisection,
//! beside the two automatic steps: `"auto"` (the fitted estimate of
//! [`crate::time_step::stable_time_step`]) and `"limit"` (the linear
//! estimate of [`crate::time_step::linear_stable_step`]).
//!
//! A probe steps the case's scene a fixed number of steps and is stable
//! when every number stays finite and the total energy never rises above
//! its start by more than [`ENERGY_RISE`]: the rod and the fluid only lose
//! energy (to viscosity), so a gain is the scheme's own. The instability
//! guard of a run (1000× the start) is far coarser: an instability that
//! saturates (the rod stretched by tens of percent, the energy a few times
//! its start) passes it.

use crate::error::SceneError;
use crate::model::{FluidModel, Model, Scheme};
use crate::scene::{Scene, ValidScene};
use crate::time_step::{
    linear_stable_step, stable_time_step, StepPolicy, TimeStep, AUTO_SAFETY, LIMIT_SAFETY,
};
use serde::{Deserialize, Serialize};

/// A probe is unstable once its total energy exceeds its start by this
/// fraction.
pub const ENERGY_RISE: f64 = 0.01;

/// The step at the limit (`time.step = "limit"`) is tight when the largest
/// stable step is at most this many times it (and safe when at least once).
pub const TIGHT_MARGIN: f64 = 1.5;

/// One point of the stability map.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StabilityCase {
    /// Shear and stretch modulus `b = b1 = b2 = b3`, g cm/s².
    pub modulus: f64,
    /// Viscosity, g/(cm s).
    pub viscosity: f64,
    /// Cells per side.
    pub grid: usize,
    /// Kernel width `c / h`.
    pub kernel_cells: usize,
    /// Time-stepping scheme.
    pub scheme: Scheme,
    /// The fluid model (`fluid.model`; a creeping-flow engine takes its
    /// default blob from `c`); `navier-stokes` where a map predates it.
    #[serde(default)]
    pub fluid_model: FluidModel,
    /// The closed twisted ring (`twisted-ring`) instead of the loop scene;
    /// absent (false) where a map predates it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub ring: bool,
}

/// The measured bracket of the stability limit for one case.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StabilityRow {
    /// The case.
    pub case: StabilityCase,
    /// The linear estimate of the stable step at the scene's start, s.
    pub estimate: f64,
    /// The fitted estimate at the scene's start (`"auto"` takes
    /// [`AUTO_SAFETY`] of it), s.
    pub fitted: f64,
    /// Largest step found stable, s.
    pub stable: f64,
    /// Smallest step found unstable, s (infinite if none was found up to the cap).
    pub unstable: f64,
    /// The step at the limit (the linear estimate evaluated along the run,
    /// without the energy monitor) stable for the probe's steps, and 1.5
    /// times it unstable: `None` where not probed.
    pub limit_probes: Option<(bool, bool)>,
    /// Steps per probe (`None` where a map predates the record of it).
    pub probe_steps: Option<u64>,
}

impl StabilityRow {
    /// The step at the limit at the start (the rod at rest: no advective
    /// limit yet), s.
    pub fn limit(&self) -> f64 {
        LIMIT_SAFETY * self.estimate
    }

    /// The automatic step at the start, s.
    pub fn auto(&self) -> f64 {
        AUTO_SAFETY * self.fitted
    }

    /// `stable / limit`: the step at the limit is safe when ≥ 1 and tight
    /// when ≤ [`TIGHT_MARGIN`].
    pub fn margin(&self) -> f64 {
        self.stable / self.limit()
    }

    /// `stable / auto`: how far below the measured limit `"auto"` steps.
    pub fn auto_margin(&self) -> f64 {
        self.stable / self.auto()
    }

    /// True when the step at the limit is safe and tight: by its own
    /// probes where it has them (the estimate follows the run), else by
    /// [`StabilityRow::margin`].
    pub fn estimate_ok(&self) -> bool {
        match self.limit_probes {
            Some((holds, tight)) => holds && tight,
            None => (1.0..=TIGHT_MARGIN).contains(&self.margin()),
        }
    }

    /// True when the step at the limit is unstable (by its probe, else
    /// above the largest fixed step measured stable).
    pub fn estimate_too_large(&self) -> bool {
        match self.limit_probes {
            Some((holds, _)) => !holds,
            None => self.margin() < 1.0,
        }
    }
}

/// The scene of a case (the loop scene, the most violent preset; or the
/// closed twisted ring) at the fixed step `dt`.
pub fn case_scene(case: &StabilityCase, dt: f64) -> Result<ValidScene, SceneError> {
    let mut s = Scene::load(if case.ring { "twisted-ring" } else { "loop" })?;
    if !case.ring {
        // Table I's seed, as when the maps in docs/stability.md were measured.
        s.set("rod.perturbation=1e-4")?;
    }
    s.set(&format!("fluid.grid={}", case.grid))?;
    s.set(&format!("kernel.width=\"{}h\"", case.kernel_cells))?;
    s.set(&format!("fluid.viscosity={}", case.viscosity))?;
    s.set(&format!("rod.shear_modulus={}", case.modulus))?;
    s.set(&format!("rod.stretch_modulus={}", case.modulus))?;
    // A probe takes its own number of steps, whatever the scene's end: a
    // fixed step longer than the scene (euler's drag limit at μ = 100 on
    // 16³ is 60-90 s, the loop scene ends at 6 s) ends it at the step.
    if dt > s.number("time.end") {
        s.set(&format!("time.end={dt}"))?;
    }
    s.set(&format!("time.step={dt}"))?;
    s.set(&format!("time.scheme={}", case.scheme.name()))?;
    s.set(&format!("fluid.model={}", case.fluid_model))?;
    s.validate()
}

/// How a probe steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Probe {
    /// A fixed step, s.
    Fixed(f64),
    /// The step at the limit (`time.step = "limit"`) times this factor.
    Limit(f64),
    /// The automatic step (`time.step = "auto"`) times this factor.
    Auto(f64),
}

/// True when `steps` steps of the case's scene keep every number finite
/// and the total energy within [`ENERGY_RISE`] of its start.
pub fn probe(case: &StabilityCase, how: Probe, steps: u64) -> Result<bool, SceneError> {
    // After a signal the bisection ends without running (its row is dropped).
    if crate::interrupt::requested() {
        return Ok(false);
    }
    let (scene_dt, step) = match how {
        Probe::Fixed(dt) => (dt, TimeStep::Fixed(dt)),
        Probe::Limit(f) => (
            1.0,
            TimeStep::Limit {
                safety: LIMIT_SAFETY * f,
            },
        ),
        Probe::Auto(f) => (
            1.0,
            TimeStep::Auto {
                safety: AUTO_SAFETY * f,
            },
        ),
    };
    let scene = case_scene(case, scene_dt)?;
    let mut model = Model::new(scene.model);
    let energy = |m: &Model| m.elastic_energy().total() + m.kinetic_energy().unwrap_or(0.0);
    let cap = energy(&model) * (1.0 + ENERGY_RISE);
    // The estimate alone: the monitor would cut a step that is too large.
    let mut policy = StepPolicy::without_monitor();
    for _ in 0..steps {
        // A signal ends the probe within a step.
        if crate::interrupt::requested() {
            return Ok(false);
        }
        let dt = policy.next(&step, &model);
        if !(dt.is_finite() && dt > 0.0) {
            return Ok(false);
        }
        let m = &mut model;
        rayon::scope(|_| m.step(dt));
        let e = energy(&model);
        if !(e.is_finite() && e <= cap && model.is_finite()) {
            return Ok(false);
        }
        policy.observe(e);
    }
    Ok(true)
}

/// True when `steps` fixed steps of `dt` are stable ([`probe`]).
pub fn is_stable(case: &StabilityCase, dt: f64, steps: u64) -> Result<bool, SceneError> {
    probe(case, Probe::Fixed(dt), steps)
}

/// Brackets the limit: starts at the step at the limit, widens by 2×
/// until the answer changes (at most 8 times), then bisects geometrically
/// `iterations` times; a probe is `steps` fixed steps of the case's scene.
/// Then probes the step at the limit itself and 1.5 times it.
pub fn measure(
    case: &StabilityCase,
    steps: u64,
    iterations: usize,
) -> Result<StabilityRow, SceneError> {
    let model = case_scene(case, 1.0)?.model;
    let estimate = linear_stable_step(&model);
    let fitted = stable_time_step(&model);
    let (mut lo, mut hi) = (f64::NAN, f64::NAN);
    let mut dt = LIMIT_SAFETY * estimate;
    if is_stable(case, dt, steps)? {
        lo = dt;
        for _ in 0..8 {
            dt *= 2.0;
            if is_stable(case, dt, steps)? {
                lo = dt;
            } else {
                hi = dt;
                break;
            }
        }
    } else {
        hi = dt;
        for _ in 0..8 {
            dt /= 2.0;
            if is_stable(case, dt, steps)? {
                lo = dt;
                break;
            }
            hi = dt;
        }
    }
    if lo.is_finite() && hi.is_finite() {
        for _ in 0..iterations {
            let mid = (lo * hi).sqrt();
            if is_stable(case, mid, steps)? {
                lo = mid;
            } else {
                hi = mid;
            }
        }
    }
    let holds = probe(case, Probe::Limit(1.0), steps)?;
    let tight = !probe(case, Probe::Limit(TIGHT_MARGIN), steps)?;
    Ok(StabilityRow {
        case: *case,
        estimate,
        fitted,
        stable: if lo.is_finite() { lo } else { 0.0 },
        unstable: if hi.is_finite() { hi } else { f64::INFINITY },
        limit_probes: Some((holds, tight)),
        probe_steps: Some(steps),
    })
}

impl StabilityRow {
    /// A table line.
    pub fn text(&self) -> String {
        let c = &self.case;
        let probes = match self.limit_probes {
            Some((holds, tight)) => format!(
                "{:>6} {:>6}",
                if holds { "stable" } else { "UNST" },
                if tight { "unst" } else { "STABLE" }
            ),
            None => format!("{:>6} {:>6}", "-", "-"),
        };
        format!(
            "{:>11}{}{} {:>6} {:>8} {:>5} {:>3}h {:>6}  {:>10.3e} {:>7.2}  {:>10.3e} {:>10.3e} {:>10.3e} {:>10.3e} {:>7.2} {probes} {}",
            c.scheme.name(),
            if c.fluid_model == FluidModel::default() {
                String::new()
            } else {
                format!(" {}", c.fluid_model)
            },
            if c.ring { " ring" } else { "" },
            c.modulus,
            c.viscosity,
            c.grid,
            c.kernel_cells,
            self.probe_steps
                .map_or_else(|| "-".to_string(), |s| s.to_string()),
            self.auto(),
            self.auto_margin(),
            self.estimate,
            self.limit(),
            self.stable,
            self.unstable,
            self.margin(),
            if self.estimate_ok() {
                "ok"
            } else if self.estimate_too_large() {
                "TOO LARGE"
            } else {
                "conservative"
            }
        )
    }

    /// The header of [`StabilityRow::text`].
    pub fn header() -> &'static str {
        "     scheme      b        μ  grid   c  steps        auto  margin    estimate      limit     stable   unstable  margin limit×1 ×1.5"
    }

    /// As a record (`ibrod stability --json`, a line each).
    pub fn record(&self) -> StabilityRecord {
        StabilityRecord {
            case: self.case,
            estimate: self.estimate,
            auto: Some(self.auto()),
            limit: Some(self.limit()),
            stable: self.stable,
            unstable: Some(self.unstable).filter(|u| u.is_finite()),
            margin: self.margin(),
            auto_margin: Some(self.auto_margin()),
            limit_stable: self.limit_probes.map(|p| p.0),
            limit_unstable_at_1_5: self.limit_probes.map(|p| p.1),
            estimate_ok: self.estimate_ok(),
            probe_steps: self.probe_steps,
        }
    }
}

/// A [`StabilityRow`] as JSON: the case, the linear estimate, the two
/// automatic steps and the measured bracket (`unstable` is `null` when no
/// step up to the cap was unstable), with the margins and verdict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StabilityRecord {
    /// The case.
    #[serde(flatten)]
    pub case: StabilityCase,
    /// The linear estimate, s (in maps measured before it, the fitted one;
    /// `--rescore` evaluates both anew).
    pub estimate: f64,
    /// `"auto"`'s step at the start, s (absent where a map predates it).
    #[serde(default)]
    pub auto: Option<f64>,
    /// `"limit"`'s step at the start, s (absent where a map predates it).
    #[serde(default)]
    pub limit: Option<f64>,
    /// Largest step found stable, s.
    pub stable: f64,
    /// Smallest step found unstable, s.
    pub unstable: Option<f64>,
    /// `stable / limit` (written for readers; `--rescore` works it out anew).
    #[serde(default)]
    pub margin: f64,
    /// `stable / auto` (likewise).
    #[serde(default)]
    pub auto_margin: Option<f64>,
    /// The step at the limit stable for the probe's steps (absent where
    /// not probed).
    #[serde(default)]
    pub limit_stable: Option<bool>,
    /// 1.5 times the step at the limit unstable (likewise).
    #[serde(default)]
    pub limit_unstable_at_1_5: Option<bool>,
    /// True when the step at the limit is safe and tight (likewise).
    #[serde(default)]
    pub estimate_ok: bool,
    /// Steps per probe (absent where a map predates the record of it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probe_steps: Option<u64>,
}

impl StabilityRecord {
    /// The row with its estimate evaluated anew (`ibrod stability
    /// --rescore`: the measured brackets do not depend on the estimate, so
    /// a map measured once scores a changed estimate; the probes of the
    /// step at the limit did, and are kept only while it is unchanged).
    pub fn rescored(&self) -> Result<StabilityRow, crate::error::SceneError> {
        let model = case_scene(&self.case, 1.0)?.model;
        let estimate = linear_stable_step(&model);
        let unchanged = self.limit.is_some_and(|a| a == LIMIT_SAFETY * estimate);
        Ok(StabilityRow {
            case: self.case,
            estimate,
            fitted: stable_time_step(&model),
            stable: self.stable,
            unstable: self.unstable.unwrap_or(f64::INFINITY),
            limit_probes: match (unchanged, self.limit_stable, self.limit_unstable_at_1_5) {
                (true, Some(a), Some(b)) => Some((a, b)),
                _ => None,
            },
            probe_steps: self.probe_steps,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fixed step longer than the scene's end is probed, not refused:
    /// euler's drag limit at μ = 100 on 16³ lies between 60 and 90 s.
    #[test]
    fn a_probe_takes_a_step_longer_than_the_scene() {
        let case = StabilityCase {
            modulus: 54.0,
            viscosity: 100.0,
            grid: 16,
            kernel_cells: 1,
            scheme: Scheme::Euler,
            fluid_model: FluidModel::NavierStokes,
            ring: false,
        };
        assert!(is_stable(&case, 60.0, 3).expect("a probe at 60 s"));
        assert!(!is_stable(&case, 400.0, 50).expect("a probe at 400 s"));
    }
}
