//! The paper's engine: periodic Navier-Stokes on the grid, coupled to the
//! rod by the generalized immersed boundary method (docs/method.md §3-4):
//! spread the loads, solve the fluid, interpolate `U` and `W`.

use super::config::{ModelConfig, Scheme};
use super::engine::{Engine, EngineState, Forcing, Response, Solve, Velocities};
use super::timing::{Stage, Timer};
use crate::fluid::{Explicit, FluidParams, FluidSolver};
use crate::grid::Grid;
use crate::ib::{Kernel, Stencils};
use crate::rod::RodLoads;
use glam::DVec3;

/// The grid fluid and the kernel stencils of the rod's points.
pub struct ImmersedEngine {
    /// The grid fluid.
    fluid: FluidSolver,
    /// The kernel `δ_c`.
    kernel: Kernel,
    /// Kernel weights of the forcing's (last) state.
    stencils: Stencils,
    /// Kernel weights of a [`Forcing::Mean`]'s end state (sized for the rod
    /// with the trapezoidal scheme, empty otherwise).
    end_stencils: Stencils,
}

impl ImmersedEngine {
    /// A fluid at rest for `config`, with the buffers its scheme needs, for
    /// a rod of `points` points.
    pub fn new(config: &ModelConfig, points: usize) -> Self {
        let kernel = Kernel::new(config.kernel_cells, config.grid.h);
        let mut fluid = FluidSolver::new(config.grid, config.fluid);
        let mean_points = match config.scheme {
            Scheme::Euler => 0,
            Scheme::Midpoint => {
                fluid.enable_midpoint();
                0
            }
            Scheme::Trapezoidal => {
                fluid.enable_trapezoidal();
                points
            }
        };
        ImmersedEngine {
            stencils: Stencils::new(&config.grid, &kernel, points),
            end_stencils: Stencils::new(&config.grid, &kernel, mean_points),
            fluid,
            kernel,
        }
    }

    /// The grid fluid.
    pub fn fluid(&self) -> &FluidSolver {
        &self.fluid
    }

    /// The grid fluid, mutable (initial velocity fields, benchmarks).
    pub fn fluid_mut(&mut self) -> &mut FluidSolver {
        &mut self.fluid
    }

    /// The kernel.
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }
}

/// The fluid's explicit right-hand side for a kind of solve.
fn explicit(kind: Solve) -> Explicit {
    match kind {
        Solve::Euler => Explicit::Euler,
        Solve::HalfStep => Explicit::Predictor,
        Solve::FullStep => Explicit::Corrector,
        Solve::Trapezoidal => Explicit::Trapezoidal,
    }
}

impl Engine for ImmersedEngine {
    /// `U = J(X) u^n`, `W = J(X)(½ D0 × u^n)`.
    fn velocities_now(
        &mut self,
        positions: &[DVec3],
        _loads: &RodLoads,
        out: &mut Velocities,
        timer: &mut Timer,
    ) {
        let g = *self.fluid.grid();
        self.stencils.update(&g, &self.kernel, positions);
        self.stencils
            .interpolate(&g, self.fluid.velocity(), &mut out.linear, &mut out.angular);
        timer.lap(Stage::Interpolate);
    }

    /// Spreads the forcing (`S g + ½ D0 × S m`, each state at its own
    /// points) into the right-hand side plane by plane inside the forward
    /// transforms, solves `(ρ/dt' - μ L_h) u = P rhs` in their last pass,
    /// transforms back (finishing `u^{n+1} = 2 v - u^n` where the kind
    /// solves for the mean `v`), and interpolates at the last state.
    fn solve(
        &mut self,
        dt: f64,
        kind: Solve,
        forcing: Forcing<'_>,
        out: Option<&mut Velocities>,
        timer: &mut Timer,
    ) {
        let g = *self.fluid.grid();
        let which = explicit(kind);
        match forcing {
            Forcing::At(s) => {
                self.stencils.update(&g, &self.kernel, s.positions);
                timer.lap(Stage::Spread);
                let (st, f, m) = (&self.stencils, &s.loads.force, &s.loads.torque);
                self.fluid
                    .transform_explicit_and_solve(dt, which, |i, plane| {
                        st.spread_plane(&g, f, m, i, plane)
                    });
            }
            Forcing::Mean { start, end } => {
                self.stencils.update(&g, &self.kernel, start.positions);
                self.end_stencils.update(&g, &self.kernel, end.positions);
                timer.lap(Stage::Spread);
                let (a, b) = (&self.stencils, &self.end_stencils);
                self.fluid
                    .transform_explicit_and_solve(dt, which, |i, [x, y, z]| {
                        let (f, m) = (&start.loads.force, &start.loads.torque);
                        a.spread_plane_weighted(&g, f, m, 0.5, i, [&mut *x, &mut *y, &mut *z]);
                        let (f, m) = (&end.loads.force, &end.loads.torque);
                        b.spread_plane_weighted(&g, f, m, 0.5, i, [x, y, z]);
                    });
            }
        }
        timer.lap(Stage::ForwardTransforms);
        if which.finishes_midpoint() {
            self.fluid.transform_velocity_and_finish_midpoint();
        } else {
            self.fluid.transform_velocity();
        }
        timer.lap(Stage::InverseTransforms);
        if let Some(out) = out {
            let at = match forcing {
                Forcing::At(_) => &self.stencils,
                Forcing::Mean { .. } => &self.end_stencils,
            };
            at.interpolate(&g, self.fluid.velocity(), &mut out.linear, &mut out.angular);
            timer.lap(Stage::Interpolate);
        }
    }

    fn state(&self) -> EngineState {
        EngineState {
            fluid: self.fluid.velocity().comps.each_ref().map(|c| c.to_vec()),
            advection_history: self
                .fluid
                .advection_history()
                .map(|(dt, h)| (dt, h.comps.each_ref().map(|c| c.to_vec()))),
        }
    }

    fn restore(&mut self, s: &EngineState) -> bool {
        let n3 = self.fluid.grid().cell_count();
        if s.fluid.iter().any(|c| c.len() != n3) {
            return false;
        }
        let history = s.advection_history.as_ref().map(|(dt, h)| (*dt, h));
        if !self.fluid.set_advection_history(history) {
            return false;
        }
        for (dst, src) in self.fluid.velocity_mut().comps.iter_mut().zip(&s.fluid) {
            dst.copy_from_slice(src);
        }
        true
    }

    fn kinetic_energy(&self) -> Option<f64> {
        Some(self.fluid.kinetic_energy())
    }

    fn is_finite(&self) -> bool {
        self.fluid.velocity().is_finite()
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
        Box::new(ImmersedResponse::new(
            *self.fluid.grid(),
            *self.fluid.params(),
            self.kernel,
            points,
        ))
    }
}

/// The grid's [`Response`]: spread, one fluid solve from rest (backward
/// Euler over `τ`, no advection), interpolate, on a fluid solver of its own.
pub struct ImmersedResponse {
    grid: Grid,
    params: FluidParams,
    kernel: Kernel,
    fluid: FluidSolver,
    stencils: Stencils,
}

impl ImmersedResponse {
    /// For a fluid of `params` on `grid`, the kernel `kernel` and `points`
    /// rod points.
    pub fn new(grid: Grid, params: FluidParams, kernel: Kernel, points: usize) -> Self {
        let params = FluidParams {
            advection: false,
            ..params
        };
        ImmersedResponse {
            grid,
            params,
            kernel,
            fluid: FluidSolver::new(grid, params),
            stencils: Stencils::new(&grid, &kernel, points),
        }
    }
}

impl Response for ImmersedResponse {
    fn respond(
        &mut self,
        positions: &[DVec3],
        tau: f64,
        force: &[DVec3],
        torque: &[DVec3],
        velocity: &mut [DVec3],
        spin: &mut [DVec3],
    ) {
        let g = self.grid;
        self.stencils.update(&g, &self.kernel, positions);
        // From rest: the explicit right-hand side `ρ/τ u` is then zero.
        self.fluid.velocity_mut().fill_zero();
        let stencils = &self.stencils;
        self.fluid
            .transform_explicit_and_solve(tau, Explicit::Euler, |i, plane| {
                stencils.spread_plane(&g, force, torque, i, plane)
            });
        self.fluid.transform_velocity();
        self.stencils
            .interpolate(&g, self.fluid.velocity(), velocity, spin);
    }

    fn inertial_time(&self) -> Option<f64> {
        // The largest symbol of −L_h is 12/h².
        let h = self.grid.h;
        let viscous_rate = self.params.viscosity * 12.0 / (h * h) / self.params.density;
        Some(1e-6 / viscous_rate.max(f64::MIN_POSITIVE))
    }
}
