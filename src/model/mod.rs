//! The physics state and one time step (docs/method.md §4).
//!
//! `Model::step` knows nothing of files, schedules or terminals; the
//! [`crate::simulation`] layer decides when anything is recorded. The model
//! holds one engine, which turns the rod's loads into its points'
//! velocities and angular velocities ([`FluidModel`], [`engine::Engine`]):
//! the immersed boundary method on the periodic grid ([`immersed`]), or
//! regularized Stokeslets and rotlets in unbounded Stokes flow
//! ([`creeping`]). The schemes ([`schemes`]) are written once against the
//! engine interface; the rod is the same for every engine.

pub mod config;
pub mod creeping;
pub mod engine;
pub mod immersed;
pub mod periodic;
pub mod schemes;
pub mod timing;

pub use config::{FluidModel, ModelConfig, RodGeometry, Scheme, CREEPING_REYNOLDS};
pub use timing::{Stage, StageTimes};

use crate::fluid::FluidSolver;
use crate::ib::Kernel;
use crate::rod::ends::{EndLoads, EndSnapshot};
use crate::rod::energy::elastic_energy;
use crate::rod::{initial, ElasticEnergy, EndTethers, Rod, RodLoads};
use creeping::CreepingEngine;
use engine::{Engine, EngineState, Forcing, Response, Solve, Velocities};
use glam::{DMat3, DVec3};
use immersed::ImmersedEngine;
use periodic::PeriodicStokesEngine;
use schemes::{Loading, RodState, Scratch};
use timing::Timer;

/// Everything [`Model::step`] reads that is not rebuilt from the
/// configuration: the state a checkpoint stores and a resumed run restores.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelState {
    /// Simulated time, s.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Rod points `X_k`, cm.
    pub positions: Vec<DVec3>,
    /// Rod triads (columns `D1, D2, D3`).
    pub triads: Vec<DMat3>,
    /// Point velocities `U_k` of the last step (the automatic step reads them).
    pub velocity: Vec<DVec3>,
    /// Triad angular velocities `W_k` of the last step.
    pub spin: Vec<DVec3>,
    /// Fluid velocity components on the grid (empty for an engine without
    /// a grid).
    pub fluid: [Vec<f64>; 3],
    /// The trapezoidal scheme's advection history: the step `dt_{n-1}` and
    /// `S_h(u^{n-1})` on the grid (`None` for the other schemes, without
    /// advection, and before the first step).
    pub advection_history: Option<(f64, [Vec<f64>; 3])>,
    /// The work done on the rod by its end loads, body force and moving
    /// tethers so far, g cm²/s² (zero for a free rod).
    pub end_work: f64,
}

impl ModelState {
    /// True when every number is finite.
    pub fn is_finite(&self) -> bool {
        self.time.is_finite()
            && self.end_work.is_finite()
            && self.positions.iter().all(|x| x.is_finite())
            && self.triads.iter().all(|d| d.is_finite())
            && self.velocity.iter().all(|x| x.is_finite())
            && self.spin.iter().all(|x| x.is_finite())
            && self.fluid.iter().all(|c| c.iter().all(|v| v.is_finite()))
            && self.advection_history.as_ref().is_none_or(|(dt, h)| {
                dt.is_finite() && h.iter().all(|c| c.iter().all(|v| v.is_finite()))
            })
    }
}

/// The engine of a model: one variant per fluid model, each an
/// implementation of [`Engine`]. A new engine is one more variant here and
/// one more arm in [`AnyEngine::new`] and [`each_engine`].
// One per model, built once: the grid engine's size is its own plans and
// buffers' headers, and a box would add a pointer to every call.
#[allow(clippy::large_enum_variant)]
pub enum AnyEngine {
    /// Periodic Navier-Stokes on the grid ([`FluidModel::NavierStokes`]).
    Immersed(ImmersedEngine),
    /// Unbounded creeping flow ([`FluidModel::Stokes`]).
    Creeping(CreepingEngine),
    /// Creeping flow in the periodic box ([`FluidModel::StokesPeriodic`]).
    Periodic(PeriodicStokesEngine),
}

/// Runs `$body` with `$e` bound to the engine inside an [`AnyEngine`].
macro_rules! each_engine {
    ($engine:expr, $e:ident => $body:expr) => {
        match $engine {
            AnyEngine::Immersed($e) => $body,
            AnyEngine::Creeping($e) => $body,
            AnyEngine::Periodic($e) => $body,
        }
    };
}

impl AnyEngine {
    /// The engine of `config`'s fluid model, at rest, for `points` points:
    /// the one place a fluid model becomes an engine.
    pub fn new(config: &ModelConfig, points: usize) -> Self {
        match config.fluid_model {
            FluidModel::NavierStokes => AnyEngine::Immersed(ImmersedEngine::new(config, points)),
            FluidModel::Stokes => AnyEngine::Creeping(CreepingEngine::new(config, points)),
            FluidModel::StokesPeriodic => {
                AnyEngine::Periodic(PeriodicStokesEngine::new(config, points))
            }
        }
    }
}

impl Engine for AnyEngine {
    fn velocities_now(
        &mut self,
        positions: &[DVec3],
        loads: &RodLoads,
        out: &mut Velocities,
        timer: &mut Timer,
    ) {
        each_engine!(self, e => e.velocities_now(positions, loads, out, timer))
    }

    fn solve(
        &mut self,
        dt: f64,
        kind: Solve,
        forcing: Forcing<'_>,
        out: Option<&mut Velocities>,
        timer: &mut Timer,
    ) {
        each_engine!(self, e => e.solve(dt, kind, forcing, out, timer))
    }

    fn state(&self) -> EngineState {
        each_engine!(self, e => e.state())
    }

    fn restore(&mut self, state: &EngineState) -> bool {
        each_engine!(self, e => e.restore(state))
    }

    fn kinetic_energy(&self) -> Option<f64> {
        each_engine!(self, e => e.kinetic_energy())
    }

    fn is_finite(&self) -> bool {
        each_engine!(self, e => e.is_finite())
    }

    fn stages(&self) -> &'static [Stage] {
        each_engine!(self, e => e.stages())
    }

    fn response(&self, points: usize) -> Box<dyn Response> {
        each_engine!(self, e => e.response(points))
    }
}

/// Fluid, rod and the coupling buffers; advanced by [`Model::step`].
pub struct Model {
    config: ModelConfig,
    kernel: Kernel,
    engine: AnyEngine,
    now: RodState,
    scratch: Scratch,
    ends: EndTethers,
    end_work: f64,
    time: f64,
    steps: u64,
    timer: Timer,
}

impl Model {
    /// The initial state of docs/method.md §5: perturbed straight rod centred in
    /// the box, fluid at rest; for a closed rod the twisted ring of Lim et al.
    /// (2008) centred in the box ([`initial::twisted_ring`]).
    pub fn new(config: ModelConfig) -> Self {
        let g = config.grid;
        let centre = DVec3::splat(g.side / 2.0) + config.geometry.offset;
        let mut rod = if config.geometry.closed {
            let ring = initial::TwistedRing {
                circumference: config.geometry.length,
                points: config.geometry.points,
                twist_turns: config.geometry.ring_twist_turns,
                perturbation: config.geometry.perturbation,
                centre,
                seed: config.geometry.ring_seed,
            };
            initial::twisted_ring(&ring, &config.material)
        } else {
            initial::perturbed_straight(
                config.geometry.length,
                config.geometry.points,
                config.geometry.perturbation,
                centre,
            )
        };
        if config.geometry.noise > 0.0 {
            crate::rod::noise::add_noise(
                &mut rod,
                config.geometry.noise,
                config.geometry.noise_seed,
            );
        }
        Self::with_rod(config, rod)
    }

    /// A model with a given rod state and the fluid at rest. An engine
    /// without a grid allocates no grid, fluid solver or stencil.
    pub fn with_rod(config: ModelConfig, rod: Rod) -> Self {
        let m = rod.n_points();
        let ends = EndTethers::new(config.ends, &rod, &config.material);
        let mut loads = RodLoads::for_rod(&rod);
        let loading = Loading {
            material: &config.material,
            ends: &ends,
        };
        loading.compute(&mut loads, &rod, 0.0);
        let scratch = Scratch::new(config.scheme, &rod, &loads);
        Model {
            kernel: Kernel::new(config.kernel_cells, config.grid.h),
            engine: AnyEngine::new(&config, m),
            now: RodState {
                rod,
                loads,
                velocities: Velocities::zeros(m),
            },
            scratch,
            ends,
            end_work: 0.0,
            time: 0.0,
            steps: 0,
            timer: Timer::default(),
            config,
        }
    }

    /// Advances by `dt` with the configured scheme (docs/method.md §4).
    pub fn step(&mut self, dt: f64) {
        let before = (!self.ends.is_free()).then(|| self.ends.snapshot(&self.now.rod, self.time));
        let loading = Loading {
            material: &self.config.material,
            ends: &self.ends,
        };
        schemes::step(
            self.config.scheme,
            self.time,
            dt,
            &mut self.engine,
            loading,
            &mut self.now,
            &mut self.scratch,
            &mut self.timer,
        );
        self.time += dt;
        self.steps += 1;
        if let Some(before) = before {
            let after: EndSnapshot = self.ends.snapshot(&self.now.rod, self.time);
            self.end_work += self.ends.work(&before, &after);
        }
    }

    /// A copy of the state a resumed run needs ([`ModelState`]).
    pub fn state(&self) -> ModelState {
        let EngineState {
            fluid,
            advection_history,
        } = self.engine.state();
        ModelState {
            time: self.time,
            steps: self.steps,
            positions: self.now.rod.positions.clone(),
            triads: self.now.rod.triads.clone(),
            velocity: self.now.velocities.linear.clone(),
            spin: self.now.velocities.angular.clone(),
            fluid,
            advection_history,
            end_work: self.end_work,
        }
    }

    /// Restores a state taken by [`Model::state`] from a model of the same
    /// configuration; the loads are recomputed from the restored rod (the
    /// same arithmetic as after a step). Returns false, changing nothing,
    /// when the sizes do not match this model.
    pub fn restore(&mut self, s: &ModelState) -> bool {
        let m = self.now.rod.n_points();
        if s.positions.len() != m
            || s.triads.len() != m
            || s.velocity.len() != m
            || s.spin.len() != m
        {
            return false;
        }
        let engine = EngineState {
            fluid: s.fluid.clone(),
            advection_history: s.advection_history.clone(),
        };
        if !self.engine.restore(&engine) {
            return false;
        }
        self.time = s.time;
        self.steps = s.steps;
        self.now.rod.positions.copy_from_slice(&s.positions);
        self.now.rod.triads.copy_from_slice(&s.triads);
        self.now.velocities.linear.copy_from_slice(&s.velocity);
        self.now.velocities.angular.copy_from_slice(&s.spin);
        self.end_work = s.end_work;
        let loading = Loading {
            material: &self.config.material,
            ends: &self.ends,
        };
        loading.compute(&mut self.now.loads, &self.now.rod, self.time);
        true
    }

    /// Turns per-stage timing of [`Model::step`] on (zeroed) or off.
    pub fn set_timing(&mut self, on: bool) {
        self.timer.set(on);
    }

    /// The stages a step of this model runs, in [`Stage::ALL`] order.
    pub fn stages(&self) -> Vec<Stage> {
        let engine = self.engine.stages();
        Stage::ALL
            .into_iter()
            .filter(|s| matches!(s, Stage::RodLoads | Stage::RodUpdate) || engine.contains(s))
            .collect()
    }

    /// Accumulated per-stage times since timing was turned on.
    pub fn timings(&self) -> Option<&StageTimes> {
        self.timer.times()
    }

    /// The configuration the model was built from.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// The kernel `δ_c` of the grid (built for every engine: the rod's
    /// radius is the kernel width).
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    /// The engine's [`Response`] for this rod, with buffers of its own (the
    /// estimate of the stable step builds one, [`crate::time_step`]).
    pub fn response(&self) -> Box<dyn Response> {
        self.engine.response(self.now.rod.n_points())
    }

    /// The rod.
    pub fn rod(&self) -> &Rod {
        &self.now.rod
    }

    /// Loads, strains and midpoint triads of the current rod state.
    pub fn loads(&self) -> &RodLoads {
        &self.now.loads
    }

    /// The loads of `rod` at the model's time into `out`: the rod's
    /// elasticity and whatever holds, pulls or presses on it (end tethers,
    /// end loads, body force, the strands' contact), as a step computes
    /// them; allocates nothing.
    pub fn loads_of(&self, rod: &Rod, out: &mut RodLoads) {
        Loading {
            material: &self.config.material,
            ends: &self.ends,
        }
        .compute(out, rod, self.time);
    }

    /// The grid fluid (`None` with an engine without one).
    pub fn fluid(&self) -> Option<&FluidSolver> {
        match &self.engine {
            AnyEngine::Immersed(e) => Some(e.fluid()),
            AnyEngine::Creeping(_) | AnyEngine::Periodic(_) => None,
        }
    }

    /// Mutable grid fluid (initial velocity fields, benchmarks).
    pub fn fluid_mut(&mut self) -> Option<&mut FluidSolver> {
        match &mut self.engine {
            AnyEngine::Immersed(e) => Some(e.fluid_mut()),
            AnyEngine::Creeping(_) | AnyEngine::Periodic(_) => None,
        }
    }

    /// Rod point velocities `U_k` of the last step.
    pub fn point_velocities(&self) -> &[DVec3] {
        &self.now.velocities.linear
    }

    /// Triad angular velocities `W_k` of the last step.
    pub fn point_spins(&self) -> &[DVec3] {
        &self.now.velocities.angular
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Elastic energy of the current state (docs/method.md §2, eq. 17).
    pub fn elastic_energy(&self) -> ElasticEnergy {
        elastic_energy(&self.now.loads, &self.config.material, self.now.rod.spacing)
    }

    /// Fluid kinetic energy `½ ρ Σ |u|² h³`; `None` for a fluid without
    /// inertia (creeping flow).
    pub fn kinetic_energy(&self) -> Option<f64> {
        self.engine.kinetic_energy()
    }

    /// The end conditions and loads of the rod, with their targets.
    pub fn end_tethers(&self) -> &EndTethers {
        &self.ends
    }

    /// The loads on the rod's ends now (`None` for a free rod).
    pub fn end_loads(&self) -> Option<EndLoads> {
        (!self.ends.is_free()).then(|| self.ends.loads(&self.now.rod, self.time))
    }

    /// The work done on the rod by its end loads, body force and moving
    /// tethers since the start, g cm²/s² (zero for a free rod).
    pub fn end_work(&self) -> f64 {
        self.end_work
    }

    /// True when rod and fluid hold only finite numbers.
    pub fn is_finite(&self) -> bool {
        self.now.rod.is_finite() && self.engine.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid::{Explicit, FluidParams};
    use crate::grid::{Grid, VectorField};
    use crate::ib::Stencils;
    use crate::rod::RodMaterial;
    use crate::testing::lcg;

    /// A small twisted rod (open or closed) on 16³ with the trapezoidal
    /// scheme, and a divergence-free fluid velocity of order 1 cm/s.
    fn moving_model(closed: bool, advection: bool) -> Model {
        let config = ModelConfig {
            grid: Grid::new(16, 10.0),
            material: RodMaterial {
                intrinsic: DVec3::new(0.5, 0.0, 4.0 * std::f64::consts::PI),
                ..RodMaterial::default()
            },
            fluid: FluidParams {
                advection,
                ..FluidParams::default()
            },
            geometry: RodGeometry {
                length: if closed {
                    2.0 * std::f64::consts::PI
                } else {
                    6.0
                },
                points: 24,
                perturbation: 1e-2,
                closed,
                ring_twist_turns: 2.0,
                ..RodGeometry::default()
            },
            scheme: Scheme::Trapezoidal,
            ..ModelConfig::default()
        };
        let mut model = Model::new(config);
        let mut seed = 11;
        let fluid = model.fluid_mut().unwrap();
        for c in &mut fluid.rhs_mut().comps {
            c.iter_mut()
                .for_each(|v| *v = 20.0 * (lcg(&mut seed) - 0.5));
        }
        // Projected (and smoothed) by one solve.
        fluid.finish_step(0.1);
        model
    }

    fn max_difference(a: &[DVec3], b: &[DVec3]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (*x - *y).length())
            .fold(0.0, f64::max)
    }

    /// One trapezoidal step against the same step written out with the
    /// public pieces: `U^n, W^n` at `X^n`; the prediction; the force
    /// `½ (S(X^n) F^n + S(X̃) F̃)`, each state's loads spread at its own
    /// points; one Crank-Nicolson solve; the correction with the mean
    /// velocity and spin.
    #[test]
    fn a_trapezoidal_step_is_the_predictor_corrector_written_out() {
        let dt = 0.01;
        for (closed, advection) in [(false, false), (false, true), (true, true)] {
            let mut model = moving_model(closed, advection);
            let cfg = *model.config();
            let g = cfg.grid;
            let u_n = model.fluid().unwrap().velocity().clone();
            assert!(u_n.max_norm() > 0.1, "the fluid moves");
            let rod_n = model.rod().clone();
            let loads_n = model.loads().clone();
            model.step(dt);
            // By hand.
            let kernel = Kernel::new(cfg.kernel_cells, g.h);
            let m = rod_n.n_points();
            let (mut u0, mut w0) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
            let mut at_start = Stencils::new(&g, &kernel, m);
            at_start.update(&g, &kernel, &rod_n.positions);
            at_start.interpolate(&g, &u_n, &mut u0, &mut w0);
            let mut predicted = rod_n.clone();
            predicted.advance(&u0, &w0, dt);
            let mut loads_p = RodLoads::for_rod(&predicted);
            loads_p.compute(&predicted, &cfg.material);
            let mut at_end = Stencils::new(&g, &kernel, m);
            at_end.update(&g, &kernel, &predicted.positions);
            let half = |v: &[DVec3]| v.iter().map(|x| *x * 0.5).collect::<Vec<_>>();
            let mut force = VectorField::zeros(&g);
            at_start.spread(
                &g,
                &half(&loads_n.force),
                &half(&loads_n.torque),
                &mut force,
            );
            at_end.spread(
                &g,
                &half(&loads_p.force),
                &half(&loads_p.torque),
                &mut force,
            );
            let mut fluid = FluidSolver::new(g, cfg.fluid);
            fluid.enable_trapezoidal();
            *fluid.velocity_mut() = u_n.clone();
            fluid.begin(dt, Explicit::Trapezoidal);
            for (r, f) in fluid.rhs_mut().comps.iter_mut().zip(&force.comps) {
                r.iter_mut().zip(f).for_each(|(r, f)| *r += f);
            }
            fluid.finish_step(0.5 * dt);
            fluid.finish_midpoint();
            let u = model.fluid().unwrap().velocity();
            let du = u
                .comps
                .iter()
                .flatten()
                .zip(fluid.velocity().comps.iter().flatten())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                du < 1e-12 * u.max_norm(),
                "{closed}, {advection}: |Δu| = {du:e}"
            );
            let (mut u1, mut w1) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
            at_end.interpolate(&g, fluid.velocity(), &mut u1, &mut w1);
            let mean = |a: &[DVec3], b: &[DVec3]| {
                a.iter()
                    .zip(b)
                    .map(|(a, b)| 0.5 * (*a + *b))
                    .collect::<Vec<_>>()
            };
            let mut corrected = rod_n.clone();
            corrected.advance(&mean(&u0, &u1), &mean(&w0, &w1), dt);
            let dx = max_difference(&model.rod().positions, &corrected.positions);
            assert!(dx < 1e-13, "{closed}, {advection}: |ΔX| = {dx:e}");
            let dd = model
                .rod()
                .triads
                .iter()
                .zip(&corrected.triads)
                .map(|(a, b)| {
                    (*a - *b)
                        .abs()
                        .to_cols_array()
                        .into_iter()
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max);
            assert!(dd < 1e-13, "{closed}, {advection}: |ΔD| = {dd:e}");
            // The step moved the rod by more than the tolerances.
            assert!(max_difference(&model.rod().positions, &rod_n.positions) > 1e-4);
        }
    }

    /// In creeping flow the trapezoidal scheme is Heun's method: `U^n, W^n`
    /// of the loads at `X^n`, `Ũ, W̃` of the predicted loads at `X̃`, and
    /// the step with their mean, bit for bit.
    #[test]
    fn a_creeping_flow_trapezoidal_step_is_heuns_method_written_out() {
        use crate::stokes::{StokesParams, StokesSolver};
        let config = ModelConfig {
            material: RodMaterial {
                intrinsic: DVec3::new(0.3, 0.0, 4.0 * std::f64::consts::PI),
                ..RodMaterial::default()
            },
            geometry: RodGeometry {
                points: 20,
                perturbation: 1e-2,
                noise: 1e-2,
                ..RodGeometry::default()
            },
            scheme: Scheme::Trapezoidal,
            fluid_model: FluidModel::Stokes,
            blob: 0.3,
            ..ModelConfig::default()
        };
        let dt = 1e-3;
        let mut model = Model::new(config);
        let rod_n = model.rod().clone();
        let loads_n = model.loads().clone();
        model.step(dt);
        let m = rod_n.n_points();
        let mut solver = StokesSolver::new(
            StokesParams {
                viscosity: config.fluid.viscosity,
                blob: config.blob,
            },
            m,
        );
        let (mut u0, mut w0) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
        solver.velocities(
            &rod_n.positions,
            &loads_n.force,
            &loads_n.torque,
            &mut u0,
            &mut w0,
        );
        let mut predicted = rod_n.clone();
        predicted.advance(&u0, &w0, dt);
        let mut loads_p = RodLoads::for_rod(&predicted);
        loads_p.compute(&predicted, &config.material);
        let (mut u1, mut w1) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
        solver.velocities(
            &predicted.positions,
            &loads_p.force,
            &loads_p.torque,
            &mut u1,
            &mut w1,
        );
        let mean = |a: &[DVec3], b: &[DVec3]| -> Vec<DVec3> {
            a.iter().zip(b).map(|(a, b)| 0.5 * (*a + *b)).collect()
        };
        let mut heun = rod_n.clone();
        heun.advance(&mean(&u0, &u1), &mean(&w0, &w1), dt);
        assert_eq!(model.rod().positions, heun.positions);
        assert_eq!(model.rod().triads, heun.triads);
        assert!(
            max_difference(&heun.positions, &rod_n.positions) > 1e-6,
            "the rod moved"
        );
    }

    /// Every scheme runs with every engine: a few steps stay finite, move
    /// the rod, and report the stages of their engine.
    #[test]
    fn every_scheme_runs_with_every_engine() {
        for fluid_model in FluidModel::ALL {
            for scheme in Scheme::ALL {
                let config = ModelConfig {
                    grid: Grid::new(16, 10.0),
                    material: RodMaterial {
                        intrinsic: DVec3::new(0.5, 0.0, 2.0),
                        ..RodMaterial::default()
                    },
                    geometry: RodGeometry {
                        points: 16,
                        perturbation: 1e-2,
                        ..RodGeometry::default()
                    },
                    scheme,
                    fluid_model,
                    blob: 0.5,
                    ..ModelConfig::default()
                };
                let mut model = Model::new(config);
                let start = model.rod().positions.clone();
                for _ in 0..3 {
                    model.step(1e-3);
                }
                let what = format!("{scheme} with {fluid_model}");
                assert!(model.is_finite(), "{what}");
                assert!(
                    max_difference(&model.rod().positions, &start) > 0.0,
                    "{what}"
                );
                assert_eq!(
                    model.kinetic_energy().is_some(),
                    fluid_model.has_inertia(),
                    "{what}"
                );
                let stages = model.stages();
                assert!(stages.contains(&Stage::RodLoads), "{what}");
                assert_eq!(
                    stages.contains(&Stage::PairSums),
                    !fluid_model.has_grid(),
                    "{what}"
                );
                assert_eq!(
                    stages.contains(&Stage::ForwardTransforms),
                    fluid_model.has_grid(),
                    "{what}"
                );
                let state = model.state();
                assert!(model.restore(&state), "{what}");
            }
        }
    }
}
