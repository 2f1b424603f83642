//! The time-step policy (`time.step`: a fixed step or `"auto"`) and the
//! estimate of the largest stable step of the explicit rod coupling that
//! `"auto"` and the instability guard's message use.
//!
//! The estimate is the linear stability limit of the scheme about the
//! rod's current state ([`linear`]): each engine contributes its
//! [`crate::model::engine::Response`] (how the fluid moves the points
//! under loads), the rod its stiffness (central differences of the model's
//! loads), and each scheme its condition. `"auto"` takes [`AUTO_SAFETY`]
//! of it, capped by the advective limit and the turn limit
//! ([`TURN_ANGLE`]), and evaluates it again along the run
//! ([`StepPolicy`]): the limit follows the rod's shape where drag
//! dominates (a loop's or a plectoneme's segments near each other move
//! together). An energy monitor halves the step while the total energy
//! rises.

pub mod linear;

use crate::model::{Model, ModelConfig, Scheme};
use linear::LinearEstimate;
use serde::{Deserialize, Serialize};

/// How the time step is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum TimeStep {
    /// A fixed step, s.
    Fixed(f64),
    /// `safety ×` the smaller of the stable-step estimate and the advective
    /// limit; the estimate evaluated again along the run ([`StepPolicy`]).
    Auto {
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
}

/// Safety factor applied by `time.step = "auto"` to the estimate: the
/// power iteration approaches the limit from above (its rate from below),
/// and the limit moves between evaluations.
pub const AUTO_SAFETY: f64 = 0.8;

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
    /// `step`: for `"auto"` the estimate is evaluated when due; the
    /// advective limit and the turn limit ([`TURN_ANGLE`]) read the largest
    /// point speed and spin of the last step.
    /// The same model state and [`StepEstimate`] give the same step.
    pub fn next(&mut self, step: &TimeStep, model: &Model) -> f64 {
        let safety = match *step {
            TimeStep::Fixed(dt) => return dt,
            TimeStep::Auto { safety } => safety,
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
        let peak = model
            .point_velocities()
            .iter()
            .map(|v| v.length())
            .fold(0.0, f64::max);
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

/// Estimated largest stable time step for `config` at its initial state, s.
pub fn stable_time_step(config: &ModelConfig) -> f64 {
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
/// other scheme's estimate for `cfg` is more than twice `this` (this
/// scheme's; euler at high viscosity, where the other schemes keep their
/// inertial limit); empty otherwise.
pub fn other_scheme_hint(cfg: &ModelConfig, this: f64) -> String {
    Scheme::ALL
        .into_iter()
        .filter(|s| *s != cfg.scheme)
        .map(|scheme| (scheme, stable_time_step(&ModelConfig { scheme, ..*cfg })))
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

    #[test]
    fn the_guard_suggests_the_scheme_whose_limit_is_larger() {
        // μ = 100: the midpoint limit is the inertial one, euler's grows with μ.
        let c = config(100.0, Scheme::Midpoint);
        let hint = other_scheme_hint(&c, stable_time_step(&c));
        assert!(hint.contains("--set time.scheme=euler"), "{hint}");
        assert!(!hint.contains("trapezoidal"), "{hint}");
        let c = config(100.0, Scheme::Euler);
        assert!(other_scheme_hint(&c, stable_time_step(&c)).is_empty());
        // μ = 0.01: all three share the inertial limit.
        let c = config(0.01, Scheme::Euler);
        assert!(other_scheme_hint(&c, stable_time_step(&c)).is_empty());
    }

    #[test]
    fn a_resumed_policy_takes_the_same_steps() {
        let c = config(1.0, Scheme::Euler);
        let mut a = Model::new(c);
        let mut policy = StepPolicy::default();
        let step = TimeStep::auto();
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
