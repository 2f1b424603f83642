//! The time-stepping schemes (docs/method.md §4), each written once
//! against the [`Engine`] interface: what differs between the grid and
//! creeping flow lives in the engines.

use super::config::Scheme;
use super::engine::{Engine, Forcing, Solve, Source, Velocities};
use super::timing::{Stage, Timer};
use crate::rod::{EndTethers, Rod, RodLoads, RodMaterial};

/// What the loads of a rod state are made of: the rod's elasticity and
/// whatever holds or loads its ends ([`EndTethers`], nothing for a free
/// rod), which may depend on time.
#[derive(Clone, Copy)]
pub struct Loading<'a> {
    /// The rod's material.
    pub material: &'a RodMaterial,
    /// End conditions, end loads and body force.
    pub ends: &'a EndTethers,
}

impl Loading<'_> {
    /// The loads of `rod` at time `t` into `loads`: elastic, then the
    /// ends' (a free rod's are the elastic loads alone, bit for bit).
    pub fn compute(&self, loads: &mut RodLoads, rod: &Rod, t: f64) {
        loads.compute(rod, self.material);
        self.ends.apply(rod, t, loads);
    }
}

/// The rod as a step leaves it: its state, the loads of that state, and
/// the velocities the last step moved it with.
#[derive(Clone, Debug)]
pub struct RodState {
    /// Points and triads.
    pub rod: Rod,
    /// Loads, strains and midpoint triads of `rod` (kept current).
    pub loads: RodLoads,
    /// `U_k, W_k` of the last step (the automatic step reads them).
    pub velocities: Velocities,
}

/// What a scheme keeps within a step, sized once for its scheme so that a
/// step allocates nothing.
#[derive(Clone, Debug)]
pub struct Scratch {
    /// `X^n, D^n`, kept through the midpoint scheme's half step and the
    /// trapezoidal scheme's prediction.
    start: Rod,
    /// The trapezoidal scheme's loads of the predicted state `X̃, D̃`
    /// (empty for the other schemes).
    predicted_loads: RodLoads,
    /// The trapezoidal scheme's `Ũ, W̃` at the predicted state (empty for
    /// the other schemes).
    end: Velocities,
}

impl Scratch {
    /// The buffers of `scheme` for `rod`.
    pub fn new(scheme: Scheme, rod: &Rod, loads: &RodLoads) -> Self {
        let trapezoidal = scheme == Scheme::Trapezoidal;
        Scratch {
            start: rod.clone(),
            predicted_loads: if trapezoidal {
                loads.clone()
            } else {
                RodLoads::new(0)
            },
            end: Velocities::zeros(if trapezoidal { rod.n_points() } else { 0 }),
        }
    }
}

/// Advances `now`, the state at time `t`, by `dt` with `scheme`, the
/// fluid by `engine`.
#[allow(clippy::too_many_arguments)]
pub fn step<E: Engine + ?Sized>(
    scheme: Scheme,
    t: f64,
    dt: f64,
    engine: &mut E,
    loading: Loading<'_>,
    now: &mut RodState,
    scratch: &mut Scratch,
    timer: &mut Timer,
) {
    timer.start();
    match scheme {
        Scheme::Euler => euler(t, dt, engine, loading, now, timer),
        Scheme::Midpoint => midpoint(t, dt, engine, loading, now, scratch, timer),
        Scheme::Trapezoidal => trapezoidal(t, dt, engine, loading, now, scratch, timer),
    }
}

/// Moves the points and rotates the triads of `rod` from `start` (when
/// given) by `dt` at `v`, then recomputes the loads of the new state, at
/// time `t_new`.
fn advance(
    now: &mut RodState,
    start: Option<&Rod>,
    dt: f64,
    t_new: f64,
    loading: Loading<'_>,
    timer: &mut Timer,
) {
    if let Some(start) = start {
        now.rod.copy_state_from(start);
    }
    now.rod
        .advance(&now.velocities.linear, &now.velocities.angular, dt);
    timer.lap(Stage::RodUpdate);
    loading.compute(&mut now.loads, &now.rod, t_new);
    timer.lap(Stage::RodLoads);
}

/// Scheme `euler` (docs/method.md §4): with the loads at `X^n`, one solve
/// for `u^{n+1}` (the grid: spread `S g + ½ D0 × S m`, solve, interpolate
/// `U, W` at `X^n`; creeping flow: `U, W` of the loads at `X^n`), then
/// `X^{n+1} = X^n + dt U`, `D^{n+1}` = `D^n` rotated by `dt W`.
fn euler<E: Engine + ?Sized>(
    t: f64,
    dt: f64,
    engine: &mut E,
    loading: Loading<'_>,
    now: &mut RodState,
    timer: &mut Timer,
) {
    let here = Source {
        positions: &now.rod.positions,
        loads: &now.loads,
    };
    engine.solve(
        dt,
        Solve::Euler,
        Forcing::At(here),
        Some(&mut now.velocities),
        timer,
    );
    advance(now, None, dt, t + dt, loading, timer);
}

/// Scheme `midpoint` (Peskin 2002 §7 with the triad rotation of Lim et
/// al. 2008):
/// 1. `U^n, W^n` of the rod now; `X^{n+1/2} = X^n + dt/2 U^n`,
///    `D^{n+1/2}` = `D^n` rotated by `dt/2 W^n`; loads at the half step.
/// 2. The half-step solve forced by those loads gives `U^{n+1/2},
///    W^{n+1/2}` at `X^{n+1/2}` (the grid: `u^{n+1/2}` by backward Euler
///    over `dt/2`); the full-step solve with the same forcing finishes the
///    fluid's step (the grid: `u^{n+1}` by Crank-Nicolson).
/// 3. `X^{n+1} = X^n + dt U^{n+1/2}`, `D^{n+1}` = `D^n` rotated by
///    `dt W^{n+1/2}`.
fn midpoint<E: Engine + ?Sized>(
    t: f64,
    dt: f64,
    engine: &mut E,
    loading: Loading<'_>,
    now: &mut RodState,
    scratch: &mut Scratch,
    timer: &mut Timer,
) {
    engine.velocities_now(&now.rod.positions, &now.loads, &mut now.velocities, timer);
    scratch.start.copy_state_from(&now.rod);
    advance(now, None, 0.5 * dt, t + 0.5 * dt, loading, timer);
    let half = Source {
        positions: &now.rod.positions,
        loads: &now.loads,
    };
    engine.solve(
        dt,
        Solve::HalfStep,
        Forcing::At(half),
        Some(&mut now.velocities),
        timer,
    );
    engine.solve(dt, Solve::FullStep, Forcing::At(half), None, timer);
    advance(now, Some(&scratch.start), dt, t + dt, loading, timer);
}

/// Scheme `trapezoidal` (IBAMR's generalized IB method; docs/method.md §4.3):
/// 1. `U^n, W^n` of the rod now.
/// 2. The prediction `X̃ = X^n + dt U^n`, `D̃` = `D^n` rotated by
///    `dt W^n`, and its loads.
/// 3. One solve forced by the mean of the two states' loads, each at its
///    own points, `½ (S(X^n) F^n + S(X̃) F̃)`, giving `Ũ, W̃` at `X̃` (the
///    grid: `u^{n+1}` by Crank-Nicolson viscosity and Adams-Bashforth
///    advection; creeping flow: the loads at `X̃`, so Heun's method).
/// 4. `X^{n+1} = X^n + dt ½ (U^n + Ũ)`, `D^{n+1}` = `D^n` rotated by
///    `dt ½ (W^n + W̃)`.
fn trapezoidal<E: Engine + ?Sized>(
    t: f64,
    dt: f64,
    engine: &mut E,
    loading: Loading<'_>,
    now: &mut RodState,
    scratch: &mut Scratch,
    timer: &mut Timer,
) {
    engine.velocities_now(&now.rod.positions, &now.loads, &mut now.velocities, timer);
    scratch.start.copy_state_from(&now.rod);
    now.rod
        .advance(&now.velocities.linear, &now.velocities.angular, dt);
    timer.lap(Stage::RodUpdate);
    loading.compute(&mut scratch.predicted_loads, &now.rod, t + dt);
    timer.lap(Stage::RodLoads);
    let forcing = Forcing::Mean {
        start: Source {
            positions: &scratch.start.positions,
            loads: &now.loads,
        },
        end: Source {
            positions: &now.rod.positions,
            loads: &scratch.predicted_loads,
        },
    };
    engine.solve(
        dt,
        Solve::Trapezoidal,
        forcing,
        Some(&mut scratch.end),
        timer,
    );
    now.velocities.average_with(&scratch.end);
    advance(now, Some(&scratch.start), dt, t + dt, loading, timer);
}
