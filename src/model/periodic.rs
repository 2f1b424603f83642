//! Creeping flow in the paper's periodic box: each solve spreads the rod's
//! loads with the immersed boundary kernel, solves the steady Stokes
//! equations on the grid in Fourier space ([`StokesBox`]) and interpolates
//! `U` and `W` back, the paper's coupling without the fluid's inertia. The
//! fluid has no state: the velocities of a rod state are those of its own
//! loads, whatever the kind of solve (as in unbounded creeping flow,
//! [`super::creeping`]).

use super::config::ModelConfig;
use super::engine::{Engine, Forcing, Response, Solve, Velocities};
use super::timing::{Stage, Timer};
use crate::fluid::stokes_box::StokesBox;
use crate::grid::VectorField;
use crate::ib::{Kernel, Stencils};
use crate::rod::RodLoads;
use glam::DVec3;

/// The periodic Stokes solver and the kernel stencils of the rod's points.
pub struct PeriodicStokesEngine {
    stokes: StokesBox,
    kernel: Kernel,
    stencils: Stencils,
}

impl PeriodicStokesEngine {
    /// The engine of `config` (its grid, kernel and viscosity) for `points`
    /// points.
    pub fn new(config: &ModelConfig, points: usize) -> Self {
        let kernel = Kernel::new(config.kernel_cells, config.grid.h);
        PeriodicStokesEngine {
            stokes: StokesBox::new(config.grid, config.fluid.viscosity),
            stencils: Stencils::new(&config.grid, &kernel, points),
            kernel,
        }
    }

    /// The velocity on the grid of the last solve, cm/s.
    pub fn velocity(&self) -> &VectorField {
        self.stokes.velocity()
    }

    /// `U, W` of the loads `loads` at `positions`: spread, one Fourier
    /// solve, interpolate.
    fn answer(
        &mut self,
        positions: &[DVec3],
        loads: &RodLoads,
        out: &mut Velocities,
        timer: &mut Timer,
    ) {
        let g = *self.stokes.grid();
        self.stencils.update(&g, &self.kernel, positions);
        let force = self.stokes.clear_force();
        self.stencils.spread(&g, &loads.force, &loads.torque, force);
        timer.lap(Stage::Spread);
        self.stokes.transform_and_solve();
        timer.lap(Stage::ForwardTransforms);
        self.stokes.transform_velocity();
        timer.lap(Stage::InverseTransforms);
        self.stencils.interpolate(
            &g,
            self.stokes.velocity(),
            &mut out.linear,
            &mut out.angular,
        );
        timer.lap(Stage::Interpolate);
    }
}

impl Engine for PeriodicStokesEngine {
    fn velocities_now(
        &mut self,
        positions: &[DVec3],
        loads: &RodLoads,
        out: &mut Velocities,
        timer: &mut Timer,
    ) {
        self.answer(positions, loads, out, timer);
    }

    /// The velocities of the forcing's last state (without memory, the
    /// fluid at the end of a step is the response to the loads there).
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
            self.answer(s.positions, s.loads, out, timer);
        }
    }

    fn is_finite(&self) -> bool {
        self.stokes.velocity().is_finite()
    }

    fn stages(&self) -> &'static [Stage] {
        &[
            Stage::Spread,
            Stage::ForwardTransforms,
            Stage::InverseTransforms,
            Stage::Interpolate,
        ]
    }

    fn response(&self, points: usize) -> Box<dyn Response> {
        Box::new(PeriodicStokesResponse {
            stokes: StokesBox::new(*self.stokes.grid(), self.stokes.viscosity()),
            stencils: Stencils::new(self.stokes.grid(), &self.kernel, points),
            kernel: self.kernel,
        })
    }
}

/// Creeping flow in the box's [`Response`]: the mobility, spread, one
/// steady solve and interpolate on a solver of its own.
pub struct PeriodicStokesResponse {
    stokes: StokesBox,
    kernel: Kernel,
    stencils: Stencils,
}

impl Response for PeriodicStokesResponse {
    fn respond(
        &mut self,
        positions: &[DVec3],
        _tau: f64,
        force: &[DVec3],
        torque: &[DVec3],
        velocity: &mut [DVec3],
        spin: &mut [DVec3],
    ) {
        let g = *self.stokes.grid();
        self.stencils.update(&g, &self.kernel, positions);
        let f = self.stokes.clear_force();
        self.stencils.spread(&g, force, torque, f);
        self.stokes.transform_and_solve();
        self.stokes.transform_velocity();
        self.stencils
            .interpolate(&g, self.stokes.velocity(), velocity, spin);
    }

    fn inertial_time(&self) -> Option<f64> {
        None
    }
}
