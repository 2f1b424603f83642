//! Unbounded creeping flow: `U` and `W` are sums of regularized
//! Stokeslets, rotlets and dipoles of every point's force and torque
//! (docs/stokes.md). The fluid has no state: the velocities of a rod state
//! are those of its own loads, whatever the kind of solve.

use super::config::ModelConfig;
use super::engine::{Engine, Forcing, Response, Solve, Velocities};
use super::timing::{Stage, Timer};
use crate::rod::RodLoads;
use crate::stokes::{StokesParams, StokesSolver};
use glam::DVec3;

/// The pairwise sums over the rod's points.
pub struct CreepingEngine {
    stokes: StokesSolver,
}

impl CreepingEngine {
    /// The engine of `config` (its viscosity and blob) for `points` points.
    pub fn new(config: &ModelConfig, points: usize) -> Self {
        let params = StokesParams {
            viscosity: config.fluid.viscosity,
            blob: config.blob,
        };
        CreepingEngine {
            stokes: StokesSolver::new(params, points),
        }
    }

    fn answer(&mut self, positions: &[DVec3], loads: &RodLoads, out: &mut Velocities) {
        self.stokes.velocities(
            positions,
            &loads.force,
            &loads.torque,
            &mut out.linear,
            &mut out.angular,
        );
    }
}

impl Engine for CreepingEngine {
    fn velocities_now(
        &mut self,
        positions: &[DVec3],
        loads: &RodLoads,
        out: &mut Velocities,
        timer: &mut Timer,
    ) {
        self.answer(positions, loads, out);
        timer.lap(Stage::PairSums);
    }

    /// The velocities of the forcing's last state: without memory, the
    /// fluid at the end of a step is the response to the loads there (so
    /// the trapezoidal scheme is Heun's method, and the midpoint scheme's
    /// full step has nothing to do).
    fn solve(
        &mut self,
        _dt: f64,
        _kind: Solve,
        forcing: Forcing<'_>,
        out: Option<&mut Velocities>,
        timer: &mut Timer,
    ) {
        if let Some(out) = out {
            let s = forcing.last();
            self.answer(s.positions, s.loads, out);
            timer.lap(Stage::PairSums);
        }
    }

    fn is_finite(&self) -> bool {
        true
    }

    fn stages(&self) -> &'static [Stage] {
        &[Stage::PairSums]
    }

    fn response(&self, points: usize) -> Box<dyn Response> {
        Box::new(CreepingResponse {
            stokes: StokesSolver::new(*self.stokes.params(), points),
        })
    }
}

/// Unbounded creeping flow's [`Response`]: the mobility, its pair sums on
/// a solver of its own.
pub struct CreepingResponse {
    stokes: StokesSolver,
}

impl Response for CreepingResponse {
    fn respond(
        &mut self,
        positions: &[DVec3],
        _tau: f64,
        force: &[DVec3],
        torque: &[DVec3],
        velocity: &mut [DVec3],
        spin: &mut [DVec3],
    ) {
        self.stokes
            .velocities(positions, force, torque, velocity, spin);
    }

    fn inertial_time(&self) -> Option<f64> {
        None
    }
}
