//! The engine interface: what every fluid model offers a time-stepping
//! scheme. An engine turns the rod's loads (force and torque at every
//! point) into the points' velocities and the triads' angular velocities,
//! keeping whatever state its fluid has. The schemes
//! ([`super::schemes`]) are written once against it and never ask which
//! engine they drive (docs/architecture.md, "One step").
//!
//! Two operations, in the terms of docs/method.md §4:
//! - [`Engine::velocities_now`]: `U, W` of the rod as it is now. The grid
//!   interpolates its current velocity `u^n` at the points; a creeping-flow
//!   engine, whose fluid has no state, answers the current loads.
//! - [`Engine::solve`]: one solve over `dt` of a given kind, forced by the
//!   loads of one rod state ([`Forcing::At`]) or by the mean of two
//!   ([`Forcing::Mean`]), returning `U, W` at the forcing's last state. The
//!   grid spreads, solves and interpolates; a creeping-flow engine answers
//!   the loads of the last state, the velocity the fluid has at the end of
//!   the step when it has no memory.

use super::timing::{Stage, Timer};
use crate::rod::RodLoads;
use glam::DVec3;

/// The points' velocities `U_k` (cm/s) and the triads' angular velocities
/// `W_k` (rad/s), a pair of buffers sized for the rod.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Velocities {
    /// `U_k`, cm/s.
    pub linear: Vec<DVec3>,
    /// `W_k`, rad/s.
    pub angular: Vec<DVec3>,
}

impl Velocities {
    /// Zeros for `points` points.
    pub fn zeros(points: usize) -> Self {
        Velocities {
            linear: vec![DVec3::ZERO; points],
            angular: vec![DVec3::ZERO; points],
        }
    }

    /// Replaces `self` by `(self + other) / 2`, point by point.
    pub fn average_with(&mut self, other: &Velocities) {
        for (u, e) in self.linear.iter_mut().zip(&other.linear) {
            *u = 0.5 * (*u + *e);
        }
        for (w, e) in self.angular.iter_mut().zip(&other.angular) {
            *w = 0.5 * (*w + *e);
        }
    }
}

/// The kind of one solve over a step `dt` (docs/method.md §4). An engine
/// without fluid state treats every kind alike: its velocities depend on
/// the forcing only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Solve {
    /// Scheme `euler`: the fluid from `t^n` to `t^{n+1}`, backward Euler
    /// viscosity, explicit advection.
    Euler,
    /// The midpoint scheme's predictor: the fluid from `t^n` to
    /// `t^{n+1/2}`; the velocities it returns advance the rod.
    HalfStep,
    /// The midpoint scheme's corrector: the fluid from `t^n` to `t^{n+1}`
    /// by Crank-Nicolson with the half step's advection and the same
    /// forcing; the rod needs no velocity from it.
    FullStep,
    /// The trapezoidal scheme's one solve: Crank-Nicolson viscosity,
    /// Adams-Bashforth advection, forced by the mean of two states' loads.
    Trapezoidal,
}

/// A rod state's positions and the loads it applies there.
#[derive(Clone, Copy)]
pub struct Source<'a> {
    /// The points `X_k`, cm.
    pub positions: &'a [DVec3],
    /// Their loads (force `g_k` and torque `m_k` on the fluid).
    pub loads: &'a RodLoads,
}

/// What forces one solve.
#[derive(Clone, Copy)]
pub enum Forcing<'a> {
    /// The loads of one state, at its points.
    At(Source<'a>),
    /// The mean of two states' loads, each at its own points:
    /// `½ (S(X^a) F^a + S(X^b) F^b)`; the velocities are wanted at `end`.
    Mean {
        /// The state at the start of the step.
        start: Source<'a>,
        /// The predicted state at its end.
        end: Source<'a>,
    },
}

impl<'a> Forcing<'a> {
    /// The state whose points the solve's velocities are wanted at (and
    /// whose loads a memoryless engine answers).
    pub fn last(&self) -> Source<'a> {
        match *self {
            Forcing::At(s) => s,
            Forcing::Mean { end, .. } => end,
        }
    }
}

/// What one engine keeps between steps, as a checkpoint stores it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EngineState {
    /// Fluid velocity components on the grid (empty for an engine without
    /// a velocity state).
    pub fluid: [Vec<f64>; 3],
    /// The trapezoidal scheme's advection history: the step `dt_{n-1}` and
    /// `S_h(u^{n-1})` on the grid (`None` for the other schemes, without
    /// advection, before the first step, and for an engine without a grid).
    pub advection_history: Option<(f64, [Vec<f64>; 3])>,
}

/// What every fluid model offers a scheme (module docs). Implementations
/// own their buffers: no call allocates.
pub trait Engine {
    /// `U, W` of the rod at `positions` as it is now, with `loads` the
    /// loads of that state, into `out`.
    fn velocities_now(
        &mut self,
        positions: &[DVec3],
        loads: &RodLoads,
        out: &mut Velocities,
        timer: &mut Timer,
    );

    /// One solve of `kind` over `dt` forced by `forcing`; `U, W` at the
    /// forcing's last state into `out` when it is given.
    fn solve(
        &mut self,
        dt: f64,
        kind: Solve,
        forcing: Forcing<'_>,
        out: Option<&mut Velocities>,
        timer: &mut Timer,
    );

    /// The state this engine keeps between steps (by default none: a
    /// creeping flow keeps no velocity between steps).
    fn state(&self) -> EngineState {
        EngineState::default()
    }

    /// Restores a state taken by [`Engine::state`] from an engine of the
    /// same configuration; false, changing nothing, when it does not fit
    /// (by default only the empty state of an engine that keeps none).
    fn restore(&mut self, state: &EngineState) -> bool {
        state.fluid.iter().all(Vec::is_empty) && state.advection_history.is_none()
    }

    /// The fluid's kinetic energy, g cm²/s²; `None` (the default) for a
    /// fluid without inertia.
    fn kinetic_energy(&self) -> Option<f64> {
        None
    }

    /// True when the engine's state holds only finite numbers.
    fn is_finite(&self) -> bool;

    /// The stages of a step this engine runs (the schemes' own, the rod's
    /// loads and update, run with every engine).
    fn stages(&self) -> &'static [Stage];

    /// This engine's [`Response`] for a rod of `points` points, with
    /// buffers of its own.
    fn response(&self, points: usize) -> Box<dyn Response>;
}

/// An engine's part in the estimate of the largest stable step
/// ([`crate::time_step`]): how its fluid moves the rod's points under
/// loads, computed on buffers of its own (the engine's state is the run's,
/// and stays untouched). Built once by [`Engine::response`]; no call
/// allocates.
pub trait Response: Send {
    /// The velocities and spins of the points at `positions` once the loads
    /// `force`, `torque` (those the rod applies to the fluid) have acted on
    /// a fluid at rest for a time `tau`, backward Euler in the viscosity:
    /// on the grid `J (ρ/τ − μ L_h)⁻¹ P S`. An engine without a fluid state
    /// returns its mobility, the same for every `tau`.
    fn respond(
        &mut self,
        positions: &[DVec3],
        tau: f64,
        force: &[DVec3],
        torque: &[DVec3],
        velocity: &mut [DVec3],
        spin: &mut [DVec3],
    );

    /// For a fluid that carries momentum from step to step: the longest
    /// time `τ` over which [`Response::respond`] still sees the fluid's
    /// inertia alone (`μ k² τ / ρ ≤ 10⁻⁶` on every mode of the grid), s.
    /// `None` for creeping flow, whose points follow the loads at once.
    fn inertial_time(&self) -> Option<f64>;
}
