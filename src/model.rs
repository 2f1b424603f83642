//! The physics state and one time step in IBAMR's order (docs/method.md §4).
//!
//! `Model::step` knows nothing of files, schedules or terminals; the
//! [`crate::simulation`] layer decides when anything is recorded. The model
//! holds one of two engines, which turn the rod's loads into its points'
//! velocities and angular velocities ([`FluidModel`]): the immersed
//! boundary method on the periodic grid, or regularized Stokeslets and
//! rotlets in unbounded Stokes flow (docs/stokes.md). The rod and the
//! schemes are the same for both.

use crate::fluid::{Explicit, FluidParams, FluidSolver};
use crate::grid::Grid;
use crate::ib::{Kernel, Stencils};
use crate::rod::energy::elastic_energy;
use crate::rod::{initial, ElasticEnergy, Rod, RodLoads, RodMaterial};
use crate::stokes::{StokesParams, StokesSolver};
use glam::{DMat3, DVec3};
use std::time::{Duration, Instant};

/// The stages of one step, in order, for benchmarks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Skew-symmetric advection and the explicit right-hand side (since
    /// they are built plane by plane inside the forward transforms' first
    /// pass, counted there; kept so that tables keep their columns).
    Advection,
    /// Kernel stencils (the spreading of force and torque is done plane by
    /// plane inside the forward transforms' first pass and counted there).
    Spread,
    /// Forward 3D transforms of the right-hand side, with the explicit
    /// right-hand side, the spreading and the Fourier solve fused in.
    ForwardTransforms,
    /// Projection and viscous solve in Fourier space (since the solve is
    /// fused into the last forward transform, counted there; kept so that
    /// tables keep their columns).
    FourierSolve,
    /// Inverse 3D transforms of the velocity.
    InverseTransforms,
    /// Interpolation of velocity and angular velocity.
    Interpolate,
    /// Moving points and rotating triads.
    RodUpdate,
    /// Strains, forces and moments of the rod.
    RodLoads,
    /// The creeping-flow engine's pairwise sums of regularized Stokeslets
    /// and rotlets.
    PairSums,
}

impl Stage {
    /// Every stage, in the order of the bench table (the step itself runs
    /// them in the order of [`Model::step`]).
    pub const ALL: [Stage; 9] = [
        Stage::RodLoads,
        Stage::Spread,
        Stage::Advection,
        Stage::ForwardTransforms,
        Stage::FourierSolve,
        Stage::InverseTransforms,
        Stage::Interpolate,
        Stage::RodUpdate,
        Stage::PairSums,
    ];

    /// True when a step of the engine of `model` has this stage.
    pub fn runs_in(&self, model: &FluidModel) -> bool {
        let stokes = matches!(model, FluidModel::Stokes { .. });
        match self {
            Stage::RodLoads | Stage::RodUpdate => true,
            Stage::PairSums => stokes,
            _ => !stokes,
        }
    }

    /// Short name for tables.
    pub fn name(&self) -> &'static str {
        match self {
            Stage::Advection => "advection",
            Stage::Spread => "spreading",
            Stage::ForwardTransforms => "forward transforms",
            Stage::FourierSolve => "Fourier solve",
            Stage::InverseTransforms => "inverse transforms",
            Stage::Interpolate => "interpolation",
            Stage::RodUpdate => "rod update",
            Stage::RodLoads => "rod loads",
            Stage::PairSums => "pair sums",
        }
    }
}

/// Time spent in each stage of the step, accumulated.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Per stage, in [`Stage::ALL`] order.
    pub total: [Duration; 9],
}

impl StageTimes {
    /// Time spent in `stage`.
    pub fn get(&self, stage: Stage) -> Duration {
        self.total[Stage::ALL.iter().position(|s| *s == stage).unwrap_or(0)]
    }
}

struct StageClock(Option<Instant>);

impl StageClock {
    fn start(on: bool) -> Self {
        StageClock(on.then(Instant::now))
    }

    fn lap(&mut self, times: &mut Option<StageTimes>, stage: Stage) {
        if let (Some(t0), Some(t)) = (self.0, times.as_mut()) {
            let now = Instant::now();
            let k = Stage::ALL.iter().position(|s| *s == stage).unwrap_or(0);
            t.total[k] += now - t0;
            self.0 = Some(now);
        }
    }
}

/// Geometry of the initial rod (docs/method.md §5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RodGeometry {
    /// Rest length `L`, cm.
    pub length: f64,
    /// Number of points `M`.
    pub points: usize,
    /// Perturbation `ε` of the initial state.
    pub perturbation: f64,
    /// Offset of the rod's centre from the box centre, cm (zero in
    /// docs/method.md §5; a fraction of `h` breaks the rod's mirror symmetry
    /// with the grid).
    pub offset: DVec3,
    /// Amplitude of the random seed of every point (cm) and triad (rad),
    /// [`crate::rod::noise`]; zero: none.
    pub noise: f64,
    /// Seed of the random perturbation.
    pub noise_seed: u64,
    /// A closed rod: `M` segments, the last joining point `M - 1`
    /// to point `0`; `length` is then the rest circumference `2π r0` and the
    /// initial state is the twisted ring ([`initial::twisted_ring`]).
    pub closed: bool,
    /// Turns of twist `p` of the closed ring's initial triads.
    pub ring_twist_turns: f64,
    /// Out-of-plane seed `δ cos 2θ` of the closed ring's points, cm.
    pub ring_seed: f64,
}

impl RodGeometry {
    /// Rest spacing `ds`: `L / (M - 1)` for an open rod, `L / M` for a closed one.
    pub fn spacing(&self) -> f64 {
        if self.closed {
            self.length / self.points.max(1) as f64
        } else {
            self.length / (self.points.max(2) - 1) as f64
        }
    }

    /// Rest radius `r0 = L / 2π` of a closed rod, cm.
    pub fn ring_rest_radius(&self) -> f64 {
        self.length / std::f64::consts::TAU
    }
}

impl Default for RodGeometry {
    fn default() -> Self {
        RodGeometry {
            length: 6.0,
            points: 120,
            perturbation: 1e-4,
            offset: DVec3::ZERO,
            noise: 0.0,
            noise_seed: 1,
            closed: false,
            ring_twist_turns: 0.0,
            ring_seed: 0.0,
        }
    }
}

/// The time-stepping scheme (in JSON records, its scene-file name).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// The paper's first-order scheme (docs/method.md §4).
    Euler,
    /// Peskin's formally second-order Runge-Kutta scheme (docs/method.md §4,
    /// Peskin 2002 §7): half step for `X`, `D`, `u`, loads at the half step,
    /// Crank-Nicolson viscosity and advection at the half step. Two fluid
    /// solves per step. The scene's default (`time.scheme`).
    #[default]
    Midpoint,
    /// The trapezoidal predictor-corrector of IBAMR's generalized IB method
    /// (docs/method.md §4.3): predict `X`, `D` with the velocity at `X^n`, the
    /// mean of the loads of the start and the predicted state, one fluid
    /// solve (Crank-Nicolson viscosity, Adams-Bashforth advection), correct
    /// with the mean of the start and the end velocities. One fluid solve
    /// per step.
    Trapezoidal,
}

impl Scheme {
    /// Every scheme, in the order the scene file documents them.
    pub const ALL: [Scheme; 3] = [Scheme::Euler, Scheme::Midpoint, Scheme::Trapezoidal];

    /// The scheme of a scene-file name (`time.scheme`).
    pub fn from_name(name: &str) -> Option<Scheme> {
        Scheme::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Fluid solves (3 forward and 3 inverse transforms each) per step.
    pub fn fluid_solves(&self) -> usize {
        match self {
            Scheme::Euler | Scheme::Trapezoidal => 1,
            Scheme::Midpoint => 2,
        }
    }

    /// The scene-file name of the scheme.
    pub fn name(&self) -> &'static str {
        match self {
            Scheme::Euler => "euler",
            Scheme::Midpoint => "midpoint",
            Scheme::Trapezoidal => "trapezoidal",
        }
    }
}

/// The fluid the rod moves in (`fluid.model`), and so the engine that turns
/// its loads into velocities.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum FluidModel {
    /// Periodic Navier-Stokes on the grid, coupled to the rod by the
    /// generalized immersed boundary method (docs/method.md §3-4): the
    /// paper's method.
    #[default]
    NavierStokes,
    /// Unbounded Stokes flow: the velocities are sums of regularized
    /// Stokeslets and rotlets over the rod's points (docs/stokes.md); no
    /// grid, no box, no density.
    Stokes {
        /// Regularization length `ε` of the blob, cm.
        blob: f64,
    },
}

impl FluidModel {
    /// The scene-file names of the models (`fluid.model`).
    pub const NAMES: [&'static str; 2] = ["navier-stokes", "stokes"];

    /// The scene-file name.
    pub fn name(&self) -> &'static str {
        match self {
            FluidModel::NavierStokes => "navier-stokes",
            FluidModel::Stokes { .. } => "stokes",
        }
    }

    /// The blob `ε` of the creeping-flow engine, cm (`None` for Navier-Stokes).
    pub fn blob(&self) -> Option<f64> {
        match self {
            FluidModel::NavierStokes => None,
            FluidModel::Stokes { blob } => Some(*blob),
        }
    }

    /// True when the fluid lives on the grid (its velocity, and so its
    /// kinetic energy, exists).
    pub fn has_grid(&self) -> bool {
        matches!(self, FluidModel::NavierStokes)
    }
}

/// Everything needed to build a [`Model`]; plain data, checked by the scene layer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelConfig {
    /// The fluid grid.
    pub grid: Grid,
    /// Kernel width `c / h`.
    pub kernel_cells: usize,
    /// Fluid constants.
    pub fluid: FluidParams,
    /// Rod constants.
    pub material: RodMaterial,
    /// Initial rod geometry.
    pub geometry: RodGeometry,
    /// Time-stepping scheme.
    pub scheme: Scheme,
    /// The fluid model and its engine.
    pub fluid_model: FluidModel,
}

/// `fluid.advection = "auto"` leaves the advection term out when
/// [`ModelConfig::reynolds_estimate`] is below this. Chosen from the
/// plectoneme scene at 64³: at μ = 10 (estimate 0.47, runs at Re ≈ 0.03)
/// the end state without advection is the same once settled (800 s) but the
/// plectoneme forms at a different time (at 400 s the run with advection is
/// still a loop turning into it); at μ = 100 (estimate 0.0047) the two runs
/// agree throughout. So the threshold sits between them.
pub const CREEPING_REYNOLDS: f64 = 0.1;

impl ModelConfig {
    /// Cells per side of the fluid grid the model allocates: 0 for the
    /// creeping-flow engine, which has none.
    pub fn fluid_cells(&self) -> usize {
        if self.fluid_model.has_grid() {
            self.grid.n
        } else {
            0
        }
    }

    /// An a priori Reynolds number `Re = ρ U L / μ` of the rod's motion,
    /// with the elastic-viscous speed `U = a k² / (μ L)`: the force scale
    /// `a k²` of the stiffest modulus `a = max(a1, a2, a3)` at the
    /// curvature scale `k = max(|κ1|, |κ2|, |τ|, 1/L)`, against a drag `μ`
    /// per unit length over the length `L`. So `Re = ρ a k² / μ²`. It
    /// overestimates the Reynolds number of the runs (peak speeds are
    /// inertia-limited at low `μ`): 4.7e5 for the loop scene, which reaches
    /// Re ≈ 500, and 0.027 for κ = 0, τ = π at μ = 10, which reaches 0.0036.
    pub fn reynolds_estimate(&self) -> f64 {
        let m = &self.material;
        let a = m.bending_modulus[0]
            .max(m.bending_modulus[1])
            .max(m.twist_modulus);
        let k = m
            .intrinsic
            .abs()
            .max_element()
            .max(1.0 / self.geometry.length);
        let mu = self.fluid.viscosity;
        self.fluid.density * a * k * k / (mu * mu)
    }
}

impl Default for ModelConfig {
    /// The scene schema's defaults (a test holds them equal): Table I of the
    /// paper, 64³ on a 10 cm box, `c = h`, 120 points, the midpoint scheme.
    fn default() -> Self {
        ModelConfig {
            grid: Grid::new(64, 10.0),
            kernel_cells: 1,
            fluid: FluidParams::default(),
            material: RodMaterial::default(),
            geometry: RodGeometry::default(),
            scheme: Scheme::default(),
            fluid_model: FluidModel::NavierStokes,
        }
    }
}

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
    /// Fluid velocity components on the grid (empty for the creeping-flow
    /// engine, which has no grid).
    pub fluid: [Vec<f64>; 3],
    /// The trapezoidal scheme's advection history: the step `dt_{n-1}` and
    /// `S_h(u^{n-1})` on the grid (`None` for the other schemes, without
    /// advection, and before the first step).
    pub advection_history: Option<(f64, [Vec<f64>; 3])>,
}

impl ModelState {
    /// True when every number is finite.
    pub fn is_finite(&self) -> bool {
        self.time.is_finite()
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

/// The engine that turns the rod's loads into its points' velocities and
/// angular velocities.
enum Engine {
    /// Spread, fluid solve, interpolate (docs/method.md §4).
    Immersed {
        /// The grid fluid.
        fluid: FluidSolver,
        /// Kernel weights of the rod points.
        stencils: Stencils,
        /// The trapezoidal scheme's kernel weights at the predicted points
        /// `X̃` (sized for the rod with that scheme, empty otherwise).
        predicted_stencils: Stencils,
    },
    /// Pairwise regularized Stokeslets and rotlets (docs/stokes.md).
    Stokes(StokesSolver),
}

/// Fluid, rod and the coupling buffers; advanced by [`Model::step`].
pub struct Model {
    config: ModelConfig,
    kernel: Kernel,
    engine: Engine,
    rod: Rod,
    /// Loads and segment strains of the current rod state.
    loads: RodLoads,
    /// `X^n, D^n` kept through the midpoint scheme's half step and the
    /// trapezoidal scheme's prediction.
    rod_start: Rod,
    /// The trapezoidal scheme's loads at the predicted state `X̃, D̃`
    /// (sized for the rod with that scheme, empty otherwise).
    predicted_loads: RodLoads,
    /// The trapezoidal scheme's `J(X̃) u^{n+1}` and its spin (sized for the
    /// rod with that scheme, empty otherwise).
    end_velocity: Vec<DVec3>,
    end_spin: Vec<DVec3>,
    velocity: Vec<DVec3>,
    spin: Vec<DVec3>,
    time: f64,
    steps: u64,
    timings: Option<StageTimes>,
}

impl Model {
    /// The initial state of docs/method.md §5: perturbed straight rod centred in
    /// the box, fluid at rest; for a closed rod the twisted ring of Lim et al.
    /// (2008) centred in the box ([`initial::twisted_ring`]).
    pub fn new(config: ModelConfig) -> Self {
        let g = config.grid;
        let centre = DVec3::splat(g.side / 2.0) + config.geometry.offset;
        if config.geometry.closed {
            let ring = initial::TwistedRing {
                circumference: config.geometry.length,
                points: config.geometry.points,
                twist_turns: config.geometry.ring_twist_turns,
                perturbation: config.geometry.perturbation,
                centre,
                seed: config.geometry.ring_seed,
            };
            let mut rod = initial::twisted_ring(&ring, &config.material);
            if config.geometry.noise > 0.0 {
                crate::rod::noise::add_noise(
                    &mut rod,
                    config.geometry.noise,
                    config.geometry.noise_seed,
                );
            }
            return Self::with_rod(config, rod);
        }
        let mut rod = initial::perturbed_straight(
            config.geometry.length,
            config.geometry.points,
            config.geometry.perturbation,
            centre,
        );
        if config.geometry.noise > 0.0 {
            crate::rod::noise::add_noise(
                &mut rod,
                config.geometry.noise,
                config.geometry.noise_seed,
            );
        }
        Self::with_rod(config, rod)
    }

    /// A model with a given rod state and the fluid at rest. With the
    /// creeping-flow engine no grid, fluid solver or stencil is allocated.
    pub fn with_rod(config: ModelConfig, rod: Rod) -> Self {
        let g = config.grid;
        let kernel = Kernel::new(config.kernel_cells, g.h);
        let m = rod.n_points();
        let mut loads = RodLoads::for_rod(&rod);
        loads.compute(&rod, &config.material);
        let trapezoidal = config.scheme == Scheme::Trapezoidal;
        let extra = if trapezoidal { m } else { 0 };
        let engine = match config.fluid_model {
            FluidModel::NavierStokes => {
                let mut fluid = FluidSolver::new(g, config.fluid);
                match config.scheme {
                    Scheme::Euler => {}
                    Scheme::Midpoint => fluid.enable_midpoint(),
                    Scheme::Trapezoidal => fluid.enable_trapezoidal(),
                }
                Engine::Immersed {
                    fluid,
                    stencils: Stencils::new(&kernel, m),
                    predicted_stencils: Stencils::new(&kernel, extra),
                }
            }
            FluidModel::Stokes { blob } => Engine::Stokes(StokesSolver::new(
                StokesParams {
                    viscosity: config.fluid.viscosity,
                    blob,
                },
                m,
            )),
        };
        let predicted_loads = if trapezoidal {
            loads.clone()
        } else {
            RodLoads::new(0)
        };
        Model {
            kernel,
            engine,
            rod_start: rod.clone(),
            predicted_loads,
            end_velocity: vec![DVec3::ZERO; extra],
            end_spin: vec![DVec3::ZERO; extra],
            loads,
            velocity: vec![DVec3::ZERO; m],
            spin: vec![DVec3::ZERO; m],
            rod,
            time: 0.0,
            steps: 0,
            timings: None,
            config,
        }
    }

    /// Advances by `dt` with the configured scheme (docs/method.md §4).
    pub fn step(&mut self, dt: f64) {
        match self.config.scheme {
            Scheme::Euler => self.step_euler(dt),
            Scheme::Midpoint => self.step_midpoint(dt),
            Scheme::Trapezoidal => self.step_trapezoidal(dt),
        }
        self.time += dt;
        self.steps += 1;
    }

    /// Scheme `euler` (docs/method.md §4):
    /// loads at `X^n` → (immersed boundary) spread `S g + ½ D0 × S m` →
    /// fluid solve for `u^{n+1}` → interpolate `U`, `W` at `X^n`, or
    /// (creeping flow) `U`, `W` summed over the kernels at `X^n` → move
    /// points, rotate triads.
    fn step_euler(&mut self, dt: f64) {
        let Model {
            config,
            kernel,
            engine,
            rod,
            loads,
            velocity,
            spin,
            timings,
            ..
        } = self;
        let g = config.grid;
        let mut clock = StageClock::start(timings.is_some());
        // 1. Loads g_k, m_k at X^n are held in loads (kept current).
        match engine {
            Engine::Immersed {
                fluid, stencils, ..
            } => {
                // 2. Eulerian force, added to the fluid's right-hand side; 3. fluid.
                stencils.update(&g, kernel, &rod.positions);
                clock.lap(timings, Stage::Spread);
                let which = Explicit::Euler;
                spread_and_solve(fluid, stencils, loads, dt, which, &mut clock, timings);
                // 4. U = J u^{n+1}, W = J(½ D0 × u^{n+1}) at X^n.
                stencils.interpolate(&g, fluid.velocity(), velocity, spin);
                clock.lap(timings, Stage::Interpolate);
            }
            Engine::Stokes(stokes) => {
                stokes.velocities(&rod.positions, &loads.force, &loads.torque, velocity, spin);
                clock.lap(timings, Stage::PairSums);
            }
        }
        // 5. X^{n+1}, D^{n+1}; loads of the new state for the next step.
        rod.advance(velocity, spin, dt);
        clock.lap(timings, Stage::RodUpdate);
        loads.compute(rod, &config.material);
        clock.lap(timings, Stage::RodLoads);
    }

    /// Scheme `midpoint` (Peskin 2002 §7 with the triad rotation of Lim et
    /// al. 2008):
    /// 1. `U^n, W^n` at `X^n` (immersed boundary: interpolated from `u^n`;
    ///    creeping flow: summed from the loads at `X^n`);
    ///    `X^{n+1/2} = X^n + dt/2 U^n`, `D^{n+1/2}` = `D^n` rotated by
    ///    `dt/2 W^n`; loads at the half step.
    /// 2. Immersed boundary: `u^{n+1/2}` by backward Euler over `dt/2`
    ///    with `S_h(u^n)` and the loads spread at `X^{n+1/2}`, and `U, W`
    ///    interpolated from it at `X^{n+1/2}`; then `u^{n+1}` by
    ///    Crank-Nicolson over `dt` with `S_h(u^{n+1/2})` and the same
    ///    force. Creeping flow: `U, W` summed from the loads at
    ///    `X^{n+1/2}`.
    /// 3. `X^{n+1} = X^n + dt U^{n+1/2}`, `D^{n+1}` = `D^n` rotated by
    ///    `dt W^{n+1/2}`.
    fn step_midpoint(&mut self, dt: f64) {
        let Model {
            config,
            kernel,
            engine,
            rod,
            loads,
            rod_start,
            velocity,
            spin,
            timings,
            ..
        } = self;
        let g = config.grid;
        let mut clock = StageClock::start(timings.is_some());
        // 1. Preliminary rod half step.
        match engine {
            Engine::Immersed {
                fluid, stencils, ..
            } => {
                stencils.update(&g, kernel, &rod.positions);
                stencils.interpolate(&g, fluid.velocity(), velocity, spin);
                clock.lap(timings, Stage::Interpolate);
            }
            Engine::Stokes(stokes) => {
                stokes.velocities(&rod.positions, &loads.force, &loads.torque, velocity, spin);
                clock.lap(timings, Stage::PairSums);
            }
        }
        rod_start.copy_state_from(rod);
        rod.advance(velocity, spin, 0.5 * dt);
        clock.lap(timings, Stage::RodUpdate);
        loads.compute(rod, &config.material);
        clock.lap(timings, Stage::RodLoads);
        // 2. U^{n+1/2}, W^{n+1/2}.
        match engine {
            Engine::Immersed {
                fluid, stencils, ..
            } => {
                // u^{n+1/2}; u^{n+1}: the same force, spread at X^{n+1/2}.
                stencils.update(&g, kernel, &rod.positions);
                clock.lap(timings, Stage::Spread);
                let which = Explicit::Predictor;
                spread_and_solve(fluid, stencils, loads, dt, which, &mut clock, timings);
                // U, W from u^{n+1/2} at X^{n+1/2}, before the corrector replaces it.
                stencils.interpolate(&g, fluid.velocity(), velocity, spin);
                clock.lap(timings, Stage::Interpolate);
                // u^{n+1} = 2 v - u^n fused into the inverse transforms.
                let which = Explicit::Corrector;
                spread_and_solve(fluid, stencils, loads, dt, which, &mut clock, timings);
            }
            Engine::Stokes(stokes) => {
                stokes.velocities(&rod.positions, &loads.force, &loads.torque, velocity, spin);
                clock.lap(timings, Stage::PairSums);
            }
        }
        // 3. The full rod step from X^n, D^n.
        rod.copy_state_from(rod_start);
        rod.advance(velocity, spin, dt);
        clock.lap(timings, Stage::RodUpdate);
        loads.compute(rod, &config.material);
        clock.lap(timings, Stage::RodLoads);
    }

    /// Scheme `trapezoidal` (IBAMR's generalized IB method; docs/method.md §4.3):
    /// 1. `U^n = J(X^n) u^n`, `W^n = J(X^n)(½ D0 × u^n)`.
    /// 2. The prediction `X̃ = X^n + dt U^n`, `D̃` = `D^n` rotated by
    ///    `dt W^n`, and its loads.
    /// 3. The force of the step: the mean of the two states' spreads, each
    ///    at its own points, `½ (S(X^n) F^n + S(X̃) F̃)`.
    /// 4. One fluid solve for `u^{n+1}`: Crank-Nicolson viscosity,
    ///    Adams-Bashforth advection ([`Explicit::Trapezoidal`]).
    /// 5. `X^{n+1} = X^n + dt ½ (U^n + Ũ)`, `D^{n+1}` = `D^n` rotated by
    ///    `dt ½ (W^n + W̃)`, with `Ũ, W̃` from `u^{n+1}` at `X̃`.
    ///
    /// The scene layer refuses this scheme with the creeping-flow engine;
    /// a model built with it directly takes Heun's step there: `U^n, W^n`
    /// summed from the loads at `X^n`, `Ũ, W̃` from the predicted loads at
    /// `X̃`, and the same correction.
    fn step_trapezoidal(&mut self, dt: f64) {
        let Model {
            config,
            kernel,
            engine,
            rod,
            loads,
            rod_start,
            predicted_loads,
            end_velocity,
            end_spin,
            velocity,
            spin,
            timings,
            ..
        } = self;
        let g = config.grid;
        let mut clock = StageClock::start(timings.is_some());
        match engine {
            Engine::Immersed {
                fluid,
                stencils,
                predicted_stencils,
            } => {
                // 1. U^n, W^n at X^n (the last step interpolated at other points).
                stencils.update(&g, kernel, &rod.positions);
                stencils.interpolate(&g, fluid.velocity(), velocity, spin);
                clock.lap(timings, Stage::Interpolate);
                if std::env::var("IBROD_TRAP_VARIANT").is_ok_and(|v| v == "half") {
                    // EXPERIMENT: the loads at the half-step prediction, spread there, one
                    // CN solve; the rod moved with J(X½) v, v = (u^n + u^{n+1})/2.
                    rod_start.copy_state_from(rod);
                    rod.advance(velocity, spin, 0.5 * dt);
                    predicted_loads.compute(rod, &config.material);
                    predicted_stencils.update(&g, kernel, &rod.positions);
                    let (end, end_loads) = (&*predicted_stencils, &*predicted_loads);
                    fluid.transform_explicit_and_solve(dt, Explicit::Trapezoidal, |i, planes| {
                        let (f, m) = (&end_loads.force, &end_loads.torque);
                        end.spread_plane(&g, f, m, i, planes);
                    });
                    fluid.transform_velocity();
                    predicted_stencils.interpolate(&g, fluid.velocity(), end_velocity, end_spin);
                    fluid.finish_midpoint();
                    rod.copy_state_from(rod_start);
                    rod.advance(end_velocity, end_spin, dt);
                    loads.compute(rod, &config.material);
                    velocity.copy_from_slice(end_velocity);
                    spin.copy_from_slice(end_spin);
                    return;
                }
                // 2. The prediction; loads holds the loads at X^n.
                rod_start.copy_state_from(rod);
                rod.advance(velocity, spin, dt);
                clock.lap(timings, Stage::RodUpdate);
                predicted_loads.compute(rod, &config.material);
                clock.lap(timings, Stage::RodLoads);
                predicted_stencils.update(&g, kernel, &rod.positions);
                clock.lap(timings, Stage::Spread);
                // 3.-4. Both halves spread into each plane as it is built.
                let (start, start_loads) = (&*stencils, &*loads);
                let (end, end_loads) = (&*predicted_stencils, &*predicted_loads);
                fluid.transform_explicit_and_solve(dt, Explicit::Trapezoidal, |i, [x, y, z]| {
                    let (f, m) = (&start_loads.force, &start_loads.torque);
                    start.spread_plane_weighted(&g, f, m, 0.5, i, [&mut *x, &mut *y, &mut *z]);
                    let (f, m) = (&end_loads.force, &end_loads.torque);
                    end.spread_plane_weighted(&g, f, m, 0.5, i, [x, y, z]);
                });
                clock.lap(timings, Stage::ForwardTransforms);
                fluid.transform_velocity_and_finish_midpoint();
                clock.lap(timings, Stage::InverseTransforms);
                // 5. Ũ, W̃ at X̃, then the correction from X^n, D^n.
                predicted_stencils.interpolate(&g, fluid.velocity(), end_velocity, end_spin);
                clock.lap(timings, Stage::Interpolate);
            }
            Engine::Stokes(stokes) => {
                stokes.velocities(&rod.positions, &loads.force, &loads.torque, velocity, spin);
                clock.lap(timings, Stage::PairSums);
                rod_start.copy_state_from(rod);
                rod.advance(velocity, spin, dt);
                clock.lap(timings, Stage::RodUpdate);
                predicted_loads.compute(rod, &config.material);
                clock.lap(timings, Stage::RodLoads);
                let (f, m) = (&predicted_loads.force, &predicted_loads.torque);
                stokes.velocities(&rod.positions, f, m, end_velocity, end_spin);
                clock.lap(timings, Stage::PairSums);
            }
        }
        for (u, e) in velocity.iter_mut().zip(end_velocity.iter()) {
            *u = 0.5 * (*u + *e);
        }
        for (w, e) in spin.iter_mut().zip(end_spin.iter()) {
            *w = 0.5 * (*w + *e);
        }
        rod.copy_state_from(rod_start);
        rod.advance(velocity, spin, dt);
        clock.lap(timings, Stage::RodUpdate);
        loads.compute(rod, &config.material);
        clock.lap(timings, Stage::RodLoads);
    }

    /// A copy of the state a resumed run needs ([`ModelState`]).
    pub fn state(&self) -> ModelState {
        let (fluid, advection_history) = match &self.engine {
            Engine::Immersed { fluid, .. } => (
                fluid.velocity().comps.clone(),
                fluid
                    .advection_history()
                    .map(|(dt, h)| (dt, h.comps.clone())),
            ),
            Engine::Stokes(_) => (Default::default(), None),
        };
        ModelState {
            time: self.time,
            steps: self.steps,
            positions: self.rod.positions.clone(),
            triads: self.rod.triads.clone(),
            velocity: self.velocity.clone(),
            spin: self.spin.clone(),
            fluid,
            advection_history,
        }
    }

    /// Restores a state taken by [`Model::state`] from a model of the same
    /// configuration; the loads are recomputed from the restored rod (the
    /// same arithmetic as after a step). Returns false, changing nothing,
    /// when the sizes do not match this model.
    pub fn restore(&mut self, s: &ModelState) -> bool {
        let m = self.rod.n_points();
        let n3 = match self.engine {
            Engine::Immersed { .. } => self.config.grid.cell_count(),
            Engine::Stokes(_) => 0,
        };
        if s.positions.len() != m
            || s.triads.len() != m
            || s.velocity.len() != m
            || s.spin.len() != m
            || s.fluid.iter().any(|c| c.len() != n3)
        {
            return false;
        }
        let history = s.advection_history.as_ref().map(|(dt, h)| (*dt, h));
        match &mut self.engine {
            Engine::Immersed { fluid, .. } => {
                if !fluid.set_advection_history(history) {
                    return false;
                }
            }
            Engine::Stokes(_) => {
                if history.is_some() {
                    return false;
                }
            }
        }
        self.time = s.time;
        self.steps = s.steps;
        self.rod.positions.copy_from_slice(&s.positions);
        self.rod.triads.copy_from_slice(&s.triads);
        self.velocity.copy_from_slice(&s.velocity);
        self.spin.copy_from_slice(&s.spin);
        if let Engine::Immersed { fluid, .. } = &mut self.engine {
            for (dst, src) in fluid.velocity_mut().comps.iter_mut().zip(&s.fluid) {
                dst.copy_from_slice(src);
            }
        }
        self.loads.compute(&self.rod, &self.config.material);
        true
    }

    /// Turns per-stage timing of [`Model::step`] on (zeroed) or off.
    pub fn set_timing(&mut self, on: bool) {
        self.timings = on.then(StageTimes::default);
    }

    /// Accumulated per-stage times since timing was turned on.
    pub fn timings(&self) -> Option<&StageTimes> {
        self.timings.as_ref()
    }

    /// The configuration the model was built from.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// The kernel.
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    /// The rod.
    pub fn rod(&self) -> &Rod {
        &self.rod
    }

    /// Loads, strains and midpoint triads of the current rod state.
    pub fn loads(&self) -> &RodLoads {
        &self.loads
    }

    /// The fluid solver of the immersed boundary engine (`None` with the
    /// creeping-flow engine, which has no grid).
    pub fn fluid(&self) -> Option<&FluidSolver> {
        match &self.engine {
            Engine::Immersed { fluid, .. } => Some(fluid),
            Engine::Stokes(_) => None,
        }
    }

    /// Mutable fluid solver (initial velocity fields, benchmarks).
    pub fn fluid_mut(&mut self) -> Option<&mut FluidSolver> {
        match &mut self.engine {
            Engine::Immersed { fluid, .. } => Some(fluid),
            Engine::Stokes(_) => None,
        }
    }

    /// Rod point velocities `U_k` interpolated in the last step.
    pub fn point_velocities(&self) -> &[DVec3] {
        &self.velocity
    }

    /// Triad angular velocities `W_k` interpolated in the last step.
    pub fn point_spins(&self) -> &[DVec3] {
        &self.spin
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
        elastic_energy(&self.loads, &self.config.material, self.rod.spacing)
    }

    /// Fluid kinetic energy `½ ρ Σ |u|² h³`; `None` in Stokes flow, which
    /// has no fluid inertia (and no grid).
    pub fn kinetic_energy(&self) -> Option<f64> {
        self.fluid().map(FluidSolver::kinetic_energy)
    }

    /// True when rod and fluid hold only finite numbers.
    pub fn is_finite(&self) -> bool {
        self.rod.is_finite() && self.fluid().is_none_or(|f| f.velocity().is_finite())
    }
}

/// Builds the fluid's right-hand side, the explicit terms of `which` plus
/// the loads spread with the current stencils, and solves
/// `(ρ/dt' - μ L_h) u = P rhs` with `dt' = which.solve_dt(dt)`
/// (docs/method.md §4 steps 2-3); after the corrector, `u^{n+1} = 2 v - u^n`
/// is done in the inverse transforms. The right-hand side is built and
/// spread plane by plane inside the first pass of the forward transforms,
/// and the Fourier solve runs inside their last pass, so all of it is
/// counted as forward transforms.
fn spread_and_solve(
    fluid: &mut FluidSolver,
    stencils: &Stencils,
    loads: &RodLoads,
    dt: f64,
    which: Explicit,
    clock: &mut StageClock,
    timings: &mut Option<StageTimes>,
) {
    let g = *fluid.grid();
    fluid.transform_explicit_and_solve(dt, which, |i, plane| {
        stencils.spread_plane(&g, &loads.force, &loads.torque, i, plane)
    });
    clock.lap(timings, Stage::ForwardTransforms);
    if which.finishes_midpoint() {
        fluid.transform_velocity_and_finish_midpoint();
    } else {
        fluid.transform_velocity();
    }
    clock.lap(timings, Stage::InverseTransforms);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::VectorField;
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
            let mut at_start = Stencils::new(&kernel, m);
            at_start.update(&g, &kernel, &rod_n.positions);
            at_start.interpolate(&g, &u_n, &mut u0, &mut w0);
            let mut predicted = rod_n.clone();
            predicted.advance(&u0, &w0, dt);
            let mut loads_p = RodLoads::for_rod(&predicted);
            loads_p.compute(&predicted, &cfg.material);
            let mut at_end = Stencils::new(&kernel, m);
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
}
