//! `ibrod stability`: the largest stable time step measured by bisection,
//! beside the estimate of [`crate::time_step::stable_time_step`].

use crate::error::SceneError;
use crate::model::{FluidModel, Scheme};
use crate::run::{run_scene, RunOptions};
use crate::scene::{Scene, ValidScene};
use crate::time_step::stable_time_step;
use serde::{Deserialize, Serialize};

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
}

/// The measured bracket of the stability limit for one case.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StabilityRow {
    /// The case.
    pub case: StabilityCase,
    /// The estimate, s.
    pub estimate: f64,
    /// Largest step found stable, s.
    pub stable: f64,
    /// Smallest step found unstable, s (infinite if none was found up to the cap).
    pub unstable: f64,
}

impl StabilityRow {
    /// `stable / estimate`: the estimate is safe when ≥ 1 and tight when ≤ 3.
    pub fn margin(&self) -> f64 {
        self.stable / self.estimate
    }

    /// True when the estimate is at or below the largest step measured
    /// stable and within 3× of it.
    pub fn estimate_ok(&self) -> bool {
        self.estimate <= self.stable && self.estimate * 3.0 >= self.stable
    }

    /// True when the estimate exceeds the largest step measured stable.
    pub fn estimate_too_large(&self) -> bool {
        self.estimate > self.stable
    }
}

/// The loop scene (the most violent preset) for a case at step `dt`.
pub fn case_scene(case: &StabilityCase, dt: f64) -> Result<ValidScene, SceneError> {
    let mut s = Scene::load("loop")?;
    // Table I's seed, as when the maps in docs/stability.md were measured.
    s.set("rod.perturbation=1e-4")?;
    s.set(&format!("fluid.grid={}", case.grid))?;
    s.set(&format!("kernel.width=\"{}h\"", case.kernel_cells))?;
    s.set(&format!("fluid.viscosity={}", case.viscosity))?;
    s.set(&format!("rod.shear_modulus={}", case.modulus))?;
    s.set(&format!("rod.stretch_modulus={}", case.modulus))?;
    s.set(&format!("time.step={dt}"))?;
    s.set(&format!("time.scheme={}", case.scheme.name()))?;
    s.set(&format!("fluid.model={}", case.fluid_model))?;
    s.validate()
}

/// True when `steps` steps of `dt` finish without the guard stopping them.
pub fn is_stable(case: &StabilityCase, dt: f64, steps: u64) -> Result<bool, SceneError> {
    // After a signal the bisection ends without running (its row is dropped).
    if crate::interrupt::requested() {
        return Ok(false);
    }
    let scene = case_scene(case, dt)?;
    let opts = RunOptions {
        steps: Some(steps),
        until: Some(dt * steps as f64 * 2.0),
        ..RunOptions::default()
    };
    Ok(run_scene(&scene, &opts, None).is_ok())
}

/// Brackets the limit: starts at the estimate, widens by 2× until the
/// answer changes (at most 8 times), then bisects geometrically
/// `iterations` times. A probe is `steps` fixed steps of the loop scene.
pub fn measure(
    case: &StabilityCase,
    steps: u64,
    iterations: usize,
) -> Result<StabilityRow, SceneError> {
    let estimate = stable_time_step(&case_scene(case, 1.0)?.model);
    let (mut lo, mut hi) = (f64::NAN, f64::NAN);
    let mut dt = estimate;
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
    Ok(StabilityRow {
        case: *case,
        estimate,
        stable: if lo.is_finite() { lo } else { 0.0 },
        unstable: if hi.is_finite() { hi } else { f64::INFINITY },
    })
}

impl StabilityRow {
    /// A table line.
    pub fn text(&self) -> String {
        let c = &self.case;
        format!(
            "{:>11}{} {:>6} {:>8} {:>5} {:>3}h  {:>10.3e} {:>10.3e} {:>10.3e} {:>7.2} {}",
            c.scheme.name(),
            if c.fluid_model == FluidModel::default() {
                String::new()
            } else {
                format!(" {}", c.fluid_model)
            },
            c.modulus,
            c.viscosity,
            c.grid,
            c.kernel_cells,
            self.estimate,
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
        "     scheme      b        μ  grid   c    estimate     stable   unstable  margin"
    }

    /// As a record (`ibrod stability --json`, a line each).
    pub fn record(&self) -> StabilityRecord {
        StabilityRecord {
            case: self.case,
            estimate: self.estimate,
            stable: self.stable,
            unstable: Some(self.unstable).filter(|u| u.is_finite()),
            margin: self.margin(),
            estimate_ok: self.estimate_ok(),
        }
    }
}

/// A [`StabilityRow`] as JSON: the case, the estimate and the measured
/// bracket (`unstable` is `null` when no step up to the cap was unstable),
/// with the margin and verdict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StabilityRecord {
    /// The case.
    #[serde(flatten)]
    pub case: StabilityCase,
    /// The estimate, s.
    pub estimate: f64,
    /// Largest step found stable, s.
    pub stable: f64,
    /// Smallest step found unstable, s.
    pub unstable: Option<f64>,
    /// `stable / estimate` (written for readers; `--rescore` works it out anew).
    #[serde(default)]
    pub margin: f64,
    /// True when the estimate is safe and tight (likewise).
    #[serde(default)]
    pub estimate_ok: bool,
}

impl StabilityRecord {
    /// The row with its estimate evaluated anew (`ibrod stability
    /// --rescore`: the measured brackets do not depend on the estimate's
    /// constants, so a map measured once scores refitted constants).
    pub fn rescored(&self) -> Result<StabilityRow, crate::error::SceneError> {
        let estimate = stable_time_step(&case_scene(&self.case, 1.0)?.model);
        Ok(StabilityRow {
            case: self.case,
            estimate,
            stable: self.stable,
            unstable: self.unstable.unwrap_or(f64::INFINITY),
        })
    }
}
