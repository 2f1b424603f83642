//! The time-step policy (`time.step`: a fixed step, `"auto"` or
//! `"limit"`) and the two estimates of the largest stable step of the
//! explicit rod coupling: the fitted formula that `"auto"` and the
//! instability guard's message use, and the linear stability limit that
//! `"limit"` follows.
//!
//! `"auto"` is the step every stored result was computed with. `"limit"`
//! runs within 1.5x of the measured limit (docs/stability.md); a buckled
//! rod's end state depends on the step there (the same page, "Stable is
//! not accurate"), so it is a step for stability studies and for runs whose
//! result has been checked against a smaller step.
//!
//! ## The fitted estimate (`"auto"`)
//!
//! Each resolved rod mode is modelled as a point of mass `m` with drag `γ`
//! and stiffness `K` whose elastic force is explicit while inertia and drag
//! are implicit (the fluid solve is backward Euler). For
//! `m (v' - v)/dt = -γ v' - K x`, `x' = x + dt v'` the scheme is stable while
//! `K dt² - 2 γ dt - 4 m ≤ 0`, i.e. `dt ≤ (γ + sqrt(γ² + 4 K m)) / K`.
//! The fluid cannot resolve rod modes shorter than the kernel, so the
//! stiffest mode that moves fluid has wavenumber `q = π / (2c)` (wavelength
//! `4c`, the kernel's support), or `π / ds` if the points are coarser.
//! Per unit length: `K = b q² + a q⁴` (stretch/shear and bending), mass
//! `m = C_m ρ c²` and drag `γ = C_γ μ`.
//!
//! The two constants were fitted to the stability map measured by `ibrod
//! stability` (loop scene, 300-step probes; b ∈ {54, 540, 5400},
//! μ ∈ {0.001, 0.01, 1, 100, 1000}, grids 32³ and 64³, c ∈ {h, 2h}; two runs of
//! the map, the smaller stable step of each case) as the values for which the
//! estimate stays at least 7 % below every measured stable step:
//! `C_γ = 130` (the viscous branch then sits within 1.1–1.9× of the limit) and
//! `C_m = 0.35` (the inertial branch, set by the soft-rod, low-viscosity rows
//! whose limit does not follow `b`; for stiff rods at low viscosity the
//! estimate is up to ~13× below the limit). docs/stability.md shows every
//! row.
//!
//! The `midpoint` and `trapezoidal` estimates are capped at
//! [`INERTIAL_CAP`] times their inertial value: their long-run limit does
//! not grow with the viscosity.
//!
//! The `midpoint` scheme has its own pair, fitted the same way to its own
//! map (`ibrod stability --schemes midpoint`, the same 60 cases): `C_m = 6.3`,
//! `C_γ = 3.9`, at least 13 % below every measured limit. Its inertial branch
//! reaches 1.5–3.7× further than euler's (the predictor's half step), but its
//! limit hardly grows with the viscosity: the corrector is Crank-Nicolson in
//! the viscous term, which damps the stiff viscous modes only weakly
//! (amplification → −1), so at μ ≥ 100 its limit is 0.06–0.16× euler's.
//!
//! The `trapezoidal` scheme's pair, fitted the same way to its map
//! (`ibrod stability --schemes trapezoidal`, the same 60 cases;
//! `assets/studies/stability-map-trapezoidal.txt`), is `C_m = 2.0`,
//! `C_γ = 3.0`: at least 11 % below every measured limit, within 3× of it
//! for 15 of the 60 cases and up to 13× below it for the rest. At
//! μ ≤ 0.01 its limit is 0.9–2.6× euler's and 0.5–1.04× midpoint's (the
//! loop scene on 64³, c = h: 0.017 s against euler's 0.013 s and
//! midpoint's 0.024 s). At μ ≥ 100 it is 0.02–0.26× euler's (0.25–3.4×
//! midpoint's), and it depends on the grid as well as on `c`, which this
//! estimate does not model (c = 0.3125 cm, b = 54, μ = 1000: 35 s on 32³,
//! 9.6 s on 64³): the velocity it predicts with, `J u^n`, carries the
//! stiff viscous modes that Crank-Nicolson leaves undamped
//! (`u^{n+1} ≈ 2 f/γ − u^n` when inertia is negligible), while the
//! corrector's mean velocity does not (docs/method.md §4.3).
//!
//! The creeping-flow engine (docs/stokes.md) has no inertia: each mode
//! relaxes at the rate `λ K` with `λ` the mobility of the mode, and an
//! explicit step is stable while `λ K dt ≤ 2` (for `euler` and for the
//! two-stage `midpoint` alike: both amplification factors leave the unit
//! disc at `λ K dt = 2`). The fastest mode that moves fluid has the
//! wavelength of the blob, `q = π / ε` (or `π / ds` if the points are
//! coarser), with `λ = 1 / (C_s μ)`, so `dt = 2 C_s μ / (b q² + a q⁴)`.
//! [`STOKES_DRAG_CONSTANT`] is fitted to the map of `ibrod stability
//! --fluid-models stokes` (docs/stokes.md, "The time step").
//!
//! ## The linear estimate (`"limit"`)
//!
//! The linear stability limit of the scheme about the rod's current state
//! ([`linear`]): each engine contributes its
//! [`crate::model::engine::Response`] (how the fluid moves the points
//! under loads), the rod its stiffness (central differences of the model's
//! loads), and each scheme its condition. `"limit"` takes [`LIMIT_SAFETY`]
//! of it, capped by the advective limit and the turn limit
//! ([`TURN_ANGLE`]), and evaluates it again along the run
//! ([`StepPolicy`]): the limit follows the rod's shape where drag
//! dominates (a loop's or a plectoneme's segments near each other move
//! together). An energy monitor halves the step while the total energy
//! rises.

pub mod linear;

use crate::model::{FluidModel, Model, ModelConfig, Scheme};
use linear::LinearEstimate;
use serde::{Deserialize, Serialize};

/// How the time step is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum TimeStep {
    /// A fixed step, s.
    Fixed(f64),
    /// `safety ×` the smaller of the fitted estimate ([`stable_time_step`])
    /// and the advective limit, re-evaluated every step.
    Auto {
        /// Factor applied to the estimate.
        safety: f64,
    },
    /// `safety ×` the smaller of the linear estimate, the advective limit
    /// and the turn limit; the estimate evaluated again along the run and
    /// the step cut while the energy rises ([`StepPolicy`]).
    Limit {
        /// Factor applied to the estimate.
        safety: f64,
    },
}

impl TimeStep {
    /// The automatic step with the default safety factor.
    pub fn auto() -> Self {
        TimeStep::Auto {
            safety: AUTO_SAFETY,
        }
    }

    /// The step at the limit with the default safety factor.
    pub fn limit() -> Self {
        TimeStep::Limit {
            safety: LIMIT_SAFETY,
        }
    }

    /// True for a step the run chooses (`"auto"` or `"limit"`).
    pub fn is_automatic(&self) -> bool {
        !matches!(self, TimeStep::Fixed(_))
    }
}

/// Mass constant `C_m` of the estimate for `euler` (see the module docs).
pub const MASS_CONSTANT: f64 = 0.35;
/// Drag constant `C_γ` of the estimate for `euler` (see the module docs).
pub const DRAG_CONSTANT: f64 = 130.0;
/// Mass constant `C_m` of the estimate for `midpoint` (see the module docs).
pub const MIDPOINT_MASS_CONSTANT: f64 = 6.3;
/// Drag constant `C_γ` of the estimate for `midpoint` (see the module docs).
pub const MIDPOINT_DRAG_CONSTANT: f64 = 3.9;

/// Mass constant `C_m` of the estimate for `trapezoidal` (see the module docs).
pub const TRAPEZOIDAL_MASS_CONSTANT: f64 = 2.0;
/// Drag constant `C_γ` of the estimate for `trapezoidal` (see the module docs).
pub const TRAPEZOIDAL_DRAG_CONSTANT: f64 = 3.0;

/// The fitted constants `(C_m, C_γ)` of `scheme`.
pub fn constants(scheme: Scheme) -> (f64, f64) {
    match scheme {
        Scheme::Euler => (MASS_CONSTANT, DRAG_CONSTANT),
        Scheme::Midpoint => (MIDPOINT_MASS_CONSTANT, MIDPOINT_DRAG_CONSTANT),
        Scheme::Trapezoidal => (TRAPEZOIDAL_MASS_CONSTANT, TRAPEZOIDAL_DRAG_CONSTANT),
    }
}

/// Safety factor applied by `time.step = "auto"` to [`stable_time_step`].
pub const AUTO_SAFETY: f64 = 0.5;

/// Drag constant `C_s` of the creeping-flow engine's estimate, both
/// schemes (see the module docs).
pub const STOKES_DRAG_CONSTANT: f64 = 100.0;

/// Stiffness `b q² + a q⁴` per unit length of the rod mode of wavenumber
/// `q`, with the largest force modulus `b` and moment modulus `a`.
fn stiffness(config: &ModelConfig, q: f64) -> f64 {
    let mat = &config.material;
    let b = mat.shear_modulus[0]
        .max(mat.shear_modulus[1])
        .max(mat.stretch_modulus);
    let a = mat.bending_modulus[0]
        .max(mat.bending_modulus[1])
        .max(mat.twist_modulus);
    let rod = b * q * q + a * q.powi(4);
    // A tethered end (docs/ends.md): its springs per unit length of the
    // point's share `ds`, the triad's over the length `π / q` the fluid
    // resolves. At the default stiffnesses (`b / ds`, `a / ds`) this stays
    // near the rod's own stiffest resolved mode; a stiffer tether lowers
    // the step.
    let ds = config.geometry.spacing();
    let tethers = if config.ends.has_tethers() {
        let (k, k_r) = config.ends.stiffness(mat, ds);
        let reach = std::f64::consts::PI / q;
        rod.max((k + k_r / (reach * reach)) / ds)
    } else {
        rod
    };
    // The strands' repulsion: a pair's spring over the point's share, as a
    // held point's tether, four times: in a plectoneme pressed together a
    // point's two segments each touch two of the other strand's (at one
    // spring the euler step at this estimate blew up once the plectoneme
    // reached the bead).
    if config.ends.contact_diameter > 0.0 {
        tethers.max(4.0 * config.ends.contact_stiffness(mat, ds) / ds)
    } else {
        tethers
    }
}

/// Estimated largest stable time step for `config`, s.
pub fn stable_time_step(config: &ModelConfig) -> f64 {
    use std::f64::consts::PI;
    let ds = config.geometry.spacing();
    let creeping_blob = match config.fluid_model {
        FluidModel::Stokes => Some(config.blob),
        // The kernel's spreading regularizes like a blob of about 1.73 c
        // (the calibration of docs/stokes.md).
        FluidModel::StokesPeriodic => {
            Some(crate::stokes::BLOB_PER_KERNEL_WIDTH * config.kernel_width())
        }
        FluidModel::NavierStokes => None,
    };
    if let Some(blob) = creeping_blob {
        let q = (PI / blob).min(PI / ds);
        return 2.0 * STOKES_DRAG_CONSTANT * config.fluid.viscosity / stiffness(config, q);
    }
    let c = config.kernel_cells as f64 * config.grid.h;
    let q = (PI / (2.0 * c)).min(PI / ds);
    let stiffness = stiffness(config, q);
    let (mass_constant, drag_constant) = constants(config.scheme);
    let mass = mass_constant * config.fluid.density * c * c;
    let drag = drag_constant * config.fluid.viscosity;
    let fitted = (drag + (drag * drag + 4.0 * stiffness * mass).sqrt()) / stiffness;
    match config.scheme {
        Scheme::Euler => fitted,
        // Crank-Nicolson in the viscosity: the limit over a long run is the
        // inertial one at every viscosity (docs/stability.md).
        Scheme::Midpoint | Scheme::Trapezoidal => {
            fitted.min(INERTIAL_CAP * 2.0 * (mass / stiffness).sqrt())
        }
    }
}

/// The midpoint and trapezoidal estimates grow with the viscosity to at
/// most this many times their inertial value (the drag-free estimate
/// `2 sqrt(m / K)`). The drag constants were fitted to 300-step probes,
/// which the viscous modes that Crank-Nicolson leaves undamped outgrow
/// only slowly: over 3000 steps the formula's step at μ = 100 ran into a
/// saturated instability on 16³, 32³ and 64³. At 1.2 the cap leaves
/// the estimate untouched up to μ ≈ 3 at b = 54 (more for stiffer rods).
pub const INERTIAL_CAP: f64 = 1.2;

/// Safety factor applied by `time.step = "limit"` to the linear estimate:
/// the power iteration approaches the limit from above (its rate from
/// below), and the limit moves between evaluations.
pub const LIMIT_SAFETY: f64 = 0.8;

/// The largest angle a triad turns in one automatic step, rad: the
/// rotational counterpart of the advective limit. The estimate linearizes
/// about a fluid at rest; where a soft rod at low viscosity releases its
/// twist, the triads spin at several rad/s and the step turns them by a
/// finite angle, which 0.3 rad a step already made unstable (the loop
/// scene, b = 54, μ = 0.01 on 32³, euler) and 0.2 did not
/// (docs/stability.md).
pub const TURN_ANGLE: f64 = 0.2;

/// Steps between the first two evaluations of the estimate in a run.
pub const FIRST_INTERVAL: u64 = 50;
/// The interval never exceeds this many steps ...
pub const MAX_INTERVAL: u64 = 500;
/// ... nor falls below this many.
pub const MIN_INTERVAL: u64 = 25;

/// The energy monitor cuts the automatic step when the total energy of a
/// step exceeds the step before's by more than this fraction ...
pub const ENERGY_RISE: f64 = 1e-6;
/// ... by this factor ...
pub const CUT: f64 = 0.5;
/// ... down to at most this fraction of the estimate; and lets it grow
/// back by [`REGROWTH`] after this many steps without a rise.
pub const CALM_STEPS: u64 = 50;
/// The factor of each regrowth, up to the estimate.
pub const REGROWTH: f64 = 1.25;
/// The smallest fraction of the estimate the monitor cuts to.
pub const SMALLEST_FRACTION: f64 = 1.0 / 1024.0;

/// What the automatic step carries from one step to the next: the last
/// evaluation of the estimate, when the next is due and the mode it
/// found (the next one's warm start), and the energy monitor's state. A
/// checkpoint holds it, so that a resumed run takes the same steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepEstimate {
    /// The estimated stable step, IEEE-754 bits.
    pub stable_bits: u64,
    /// The step count of the evaluation.
    pub at_step: u64,
    /// Steps from it to the next evaluation.
    pub interval: u64,
    /// The stiffest mode found: per point the shift's then the turn's
    /// three components, IEEE-754 bits.
    pub mode_bits: Vec<u64>,
    /// The monitor's fraction of the estimate, IEEE-754 bits (1 when absent).
    #[serde(default = "one_bits")]
    pub fraction_bits: u64,
    /// Steps since the monitor last cut or let the step grow.
    #[serde(default)]
    pub calm: u64,
    /// The total energy after the last step, IEEE-754 bits.
    #[serde(default)]
    pub energy_bits: Option<u64>,
}

fn one_bits() -> u64 {
    1f64.to_bits()
}

impl StepEstimate {
    /// The estimated stable step, s.
    pub fn stable(&self) -> f64 {
        f64::from_bits(self.stable_bits)
    }

    /// The energy monitor's fraction of the estimate the step takes.
    pub fn fraction(&self) -> f64 {
        f64::from_bits(self.fraction_bits)
    }
}

/// The automatic step of a run: its estimator (the engine's response and
/// scratch, built at the first step) and its [`StepEstimate`].
pub struct StepPolicy {
    estimator: Option<LinearEstimate>,
    estimate: Option<StepEstimate>,
    /// Responses computed by the evaluations so far (cost).
    responses: usize,
    /// Whether [`StepPolicy::observe`] acts.
    monitor: bool,
}

impl Default for StepPolicy {
    fn default() -> Self {
        StepPolicy {
            estimator: None,
            estimate: None,
            responses: 0,
            monitor: true,
        }
    }
}

impl StepPolicy {
    /// A policy that continues from `estimate` (a checkpoint's), or starts
    /// afresh.
    pub fn resume(estimate: Option<StepEstimate>) -> Self {
        StepPolicy {
            estimate,
            ..Default::default()
        }
    }

    /// A policy whose energy monitor never cuts the step: the estimate
    /// alone (`ibrod stability` measures it so).
    pub fn without_monitor() -> Self {
        StepPolicy {
            monitor: false,
            ..Default::default()
        }
    }

    /// The step to take next from the state of `model` with the policy
    /// `step`. For `"auto"`, the fitted estimate capped by the advective
    /// limit, which reads the largest point speed of the last step. For
    /// `"limit"`, the linear estimate is evaluated when due; the advective
    /// limit and the turn limit ([`TURN_ANGLE`]) read the largest point
    /// speed and spin of the last step.
    /// The same model state and [`StepEstimate`] give the same step.
    pub fn next(&mut self, step: &TimeStep, model: &Model) -> f64 {
        let peak = || {
            model
                .point_velocities()
                .iter()
                .map(|v| v.length())
                .fold(0.0, f64::max)
        };
        let safety = match *step {
            TimeStep::Fixed(dt) => return dt,
            TimeStep::Auto { safety } => {
                let config = model.config();
                let length = advective_length(config);
                return safety * stable_time_step(config).min(advective_time_step(length, peak()));
            }
            TimeStep::Limit { safety } => safety,
        };
        let steps = model.steps();
        let due = self
            .estimate
            .as_ref()
            .is_none_or(|e| steps >= e.at_step.saturating_add(e.interval) || steps < e.at_step);
        if due {
            self.evaluate(model);
        }
        let (stable, fraction) = self
            .estimate
            .as_ref()
            .map_or((f64::INFINITY, 1.0), |e| (e.stable(), e.fraction()));
        let config = model.config();
        let peak = peak();
        let spin = model
            .point_spins()
            .iter()
            .map(|w| w.length())
            .fold(0.0, f64::max);
        let turn_limit = if spin > 0.0 {
            TURN_ANGLE / spin
        } else {
            f64::INFINITY
        };
        safety
            * fraction
            * stable
                .min(advective_time_step(advective_length(config), peak))
                .min(turn_limit)
    }

    /// Tells the energy monitor the total energy after a step (less the
    /// work the end loads have done, for a loaded rod): a rise
    /// beyond [`ENERGY_RISE`] over the step before cuts the automatic step
    /// by [`CUT`]; [`CALM_STEPS`] without one let it grow back by
    /// [`REGROWTH`]. (The rod and the fluid only lose energy; a gain is the
    /// scheme's.) Nothing for a fixed step or before the first estimate.
    pub fn observe(&mut self, energy: f64) {
        let Some(e) = self.estimate.as_mut().filter(|_| self.monitor) else {
            return;
        };
        let mut fraction = e.fraction();
        // A rise by more than ENERGY_RISE of its size (the energy less the
        // loads' work can be negative); a NaN counts as one.
        let rose = |last: f64| {
            let bound = if last >= 0.0 {
                last * (1.0 + ENERGY_RISE)
            } else {
                last * (1.0 - ENERGY_RISE)
            };
            energy.is_nan() || energy > bound
        };
        match e.energy_bits.map(f64::from_bits) {
            Some(last) if rose(last) => {
                fraction = (fraction * CUT).max(SMALLEST_FRACTION);
                e.calm = 0;
            }
            _ => {
                e.calm += 1;
                if e.calm >= CALM_STEPS && fraction < 1.0 {
                    fraction = (fraction * REGROWTH).min(1.0);
                    e.calm = 0;
                }
            }
        }
        e.fraction_bits = fraction.to_bits();
        e.energy_bits = Some(energy.to_bits());
    }

    /// Evaluates the estimate about the model's state, warm started from
    /// the last evaluation's mode; allocates nothing after the first.
    fn evaluate(&mut self, model: &Model) {
        let estimator = self
            .estimator
            .get_or_insert_with(|| LinearEstimate::new(model));
        let warm = self
            .estimate
            .as_ref()
            .map(|e| (e.mode_bits.as_slice(), e.stable()));
        let e = estimator.stable_step(model.rod(), &mut |rod, out| model.loads_of(rod, out), warm);
        self.responses += e.responses;
        let interval = match &self.estimate {
            None => FIRST_INTERVAL,
            Some(p) => {
                let change = (e.step / p.stable()).ln().abs();
                if change < 0.02 {
                    (2 * p.interval).min(MAX_INTERVAL)
                } else if change > 0.05 || !change.is_finite() {
                    (p.interval / 2).max(MIN_INTERVAL)
                } else {
                    p.interval
                }
            }
        };
        // The monitor's state carries over from the last evaluation.
        let next = self.estimate.get_or_insert_with(|| StepEstimate {
            stable_bits: 0,
            at_step: 0,
            interval: 0,
            mode_bits: Vec::new(),
            fraction_bits: one_bits(),
            calm: 0,
            energy_bits: None,
        });
        next.stable_bits = e.step.to_bits();
        next.at_step = model.steps();
        next.interval = interval;
        estimator.mode_bits(&mut next.mode_bits);
    }

    /// The policy's state for a checkpoint (`None` before the first
    /// evaluation and for a fixed step).
    pub fn estimate(&self) -> Option<&StepEstimate> {
        self.estimate.as_ref()
    }

    /// Responses (fluid solves or pair sums) the evaluations have cost.
    pub fn responses(&self) -> usize {
        self.responses
    }
}

/// The linear estimate of the largest stable time step for `config` at its
/// initial state, s.
pub fn linear_stable_step(config: &ModelConfig) -> f64 {
    let model = Model::new(*config);
    let mut e = LinearEstimate::new(&model);
    e.stable_step(model.rod(), &mut |rod, out| model.loads_of(rod, out), None)
        .step
}

/// The length a point may move in one automatic step: the mesh width `h`,
/// or the blob `ε` of the creeping-flow engine (whose kernels change over
/// `ε`), cm.
pub fn advective_length(config: &ModelConfig) -> f64 {
    config.stokes_blob().unwrap_or(config.grid.h)
}

/// Advective limit `h / max|u|` (infinite for fluid at rest), s.
pub fn advective_time_step(h: f64, max_speed: f64) -> f64 {
    if max_speed > 0.0 {
        h / max_speed
    } else {
        f64::INFINITY
    }
}

/// `, or --set time.scheme=euler (estimated stable step 1.5e0 s)` when the
/// other scheme's `estimate` ([`stable_time_step`] or
/// [`linear_stable_step`]) for `cfg` is more than twice `this` (this
/// scheme's); empty otherwise.
pub fn other_scheme_hint(
    cfg: &ModelConfig,
    this: f64,
    estimate: fn(&ModelConfig) -> f64,
) -> String {
    Scheme::ALL
        .into_iter()
        .filter(|s| *s != cfg.scheme)
        .map(|scheme| (scheme, estimate(&ModelConfig { scheme, ..*cfg })))
        .filter(|(_, dt)| *dt > 2.0 * this)
        .map(|(scheme, dt)| {
            format!(
                ", or --set time.scheme={} (estimated stable step {dt:.3e} s)",
                scheme.name()
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(viscosity: f64, scheme: Scheme) -> ModelConfig {
        let mut c = ModelConfig {
            scheme,
            grid: crate::grid::Grid::new(16, 10.0),
            ..ModelConfig::default()
        };
        c.fluid.viscosity = viscosity;
        c
    }

    fn hint(c: &ModelConfig) -> String {
        other_scheme_hint(c, stable_time_step(c), stable_time_step)
    }

    fn linear_hint(c: &ModelConfig) -> String {
        other_scheme_hint(c, linear_stable_step(c), linear_stable_step)
    }

    #[test]
    fn the_guard_suggests_the_scheme_whose_limit_is_larger() {
        // (The default grid, where the fitted constants were fitted.)
        let main = |viscosity, scheme| ModelConfig {
            grid: ModelConfig::default().grid,
            ..config(viscosity, scheme)
        };
        // The fitted estimate. μ = 100: the midpoint limit hardly grows
        // with μ, euler's does.
        let h = hint(&main(100.0, Scheme::Midpoint));
        assert!(h.contains("--set time.scheme=euler"), "{h}");
        assert!(hint(&main(100.0, Scheme::Euler)).is_empty());
        // μ = 0.01: the midpoint scheme reaches further.
        let h = hint(&main(0.01, Scheme::Euler));
        assert!(h.contains("--set time.scheme=midpoint"), "{h}");
        assert!(hint(&main(0.01, Scheme::Midpoint)).is_empty());
        // The trapezoidal scheme's viscous limit is the shortest.
        let h = hint(&main(100.0, Scheme::Trapezoidal));
        assert!(h.contains("--set time.scheme=euler"), "{h}");
        assert!(hint(&main(0.01, Scheme::Trapezoidal)).is_empty());
        // The linear estimate. μ = 100: the midpoint limit is the inertial
        // one, euler's grows with μ.
        let h = linear_hint(&config(100.0, Scheme::Midpoint));
        assert!(h.contains("--set time.scheme=euler"), "{h}");
        assert!(!h.contains("trapezoidal"), "{h}");
        assert!(linear_hint(&config(100.0, Scheme::Euler)).is_empty());
        // μ = 0.01: all three share the inertial limit.
        assert!(linear_hint(&config(0.01, Scheme::Euler)).is_empty());
    }

    #[test]
    fn a_resumed_policy_takes_the_same_steps() {
        let c = config(1.0, Scheme::Euler);
        let mut a = Model::new(c);
        let mut policy = StepPolicy::default();
        let step = TimeStep::limit();
        let mut steps = Vec::new();
        let mut saved = None;
        for n in 0..120 {
            if n == 70 {
                saved = Some((a.state(), policy.estimate().cloned()));
            }
            let dt = policy.next(&step, &a);
            steps.push(dt.to_bits());
            a.step(dt);
        }
        let (state, estimate) = saved.expect("saved");
        let mut b = Model::new(c);
        assert!(b.restore(&state));
        let mut resumed = StepPolicy::resume(estimate);
        for dt in &steps[70..] {
            let d = resumed.next(&step, &b);
            assert_eq!(d.to_bits(), *dt);
            b.step(d);
        }
        assert!(policy.responses() > 0);
    }
}
