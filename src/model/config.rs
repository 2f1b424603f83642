//! What a [`super::Model`] is built from: plain, checked data (the scene
//! layer fills it in), with the names of the schemes and fluid models as
//! scene files, records and the command line spell them.

use crate::fluid::FluidParams;
use crate::grid::Grid;
use crate::rod::{Ends, RodMaterial};
use glam::DVec3;
use serde::{Deserialize, Serialize};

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
    /// initial state is the twisted ring ([`crate::rod::initial::twisted_ring`]).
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

/// The time-stepping scheme (`time.scheme`; in JSON records and on the
/// command line, the same name).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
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
    /// per step; in creeping flow, Heun's method.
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

impl std::fmt::Display for Scheme {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Scheme {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Scheme::from_name(s.trim()).ok_or_else(|| {
            format!(
                "\"{s}\" is not a scheme; the schemes are {}",
                Scheme::ALL.map(|s| s.name()).join(", ")
            )
        })
    }
}

/// The fluid the rod moves in (`fluid.model`), and so the engine that turns
/// its loads into velocities. The one form of the choice: scene files,
/// recordings' facts, study records and the command line all spell it by
/// [`FluidModel::name`] (`"navier-stokes"` where a record predates it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FluidModel {
    /// Periodic Navier-Stokes on the grid, coupled to the rod by the
    /// generalized immersed boundary method (docs/method.md §3-4): the
    /// paper's method.
    #[default]
    NavierStokes,
    /// Unbounded Stokes flow: the velocities are sums of regularized
    /// Stokeslets and rotlets over the rod's points (docs/stokes.md); no
    /// grid, no box, no density. Its blob is [`ModelConfig::blob`].
    Stokes,
    /// Creeping flow in the paper's periodic box: the steady Stokes
    /// equations on the grid, with the immersed boundary kernel's spreading
    /// and interpolation (docs/stokes.md); no density, no velocity kept
    /// between steps.
    StokesPeriodic,
}

impl FluidModel {
    /// Every fluid model, in the order the scene file documents them.
    pub const ALL: [FluidModel; 3] = [
        FluidModel::NavierStokes,
        FluidModel::Stokes,
        FluidModel::StokesPeriodic,
    ];

    /// The scene-file names of the models (`fluid.model`).
    pub const NAMES: [&'static str; 3] = ["navier-stokes", "stokes", "stokes-periodic"];

    /// The scene-file name.
    pub fn name(&self) -> &'static str {
        match self {
            FluidModel::NavierStokes => Self::NAMES[0],
            FluidModel::Stokes => Self::NAMES[1],
            FluidModel::StokesPeriodic => Self::NAMES[2],
        }
    }

    /// The model of a scene-file name.
    pub fn from_name(name: &str) -> Option<FluidModel> {
        FluidModel::ALL.into_iter().find(|m| m.name() == name)
    }

    /// True when the fluid lives on the periodic grid (the box and the
    /// mesh width matter; the rod must fit in the box).
    pub fn has_grid(&self) -> bool {
        matches!(self, FluidModel::NavierStokes | FluidModel::StokesPeriodic)
    }

    /// True when the fluid has inertia: a density, a velocity kept from
    /// step to step, and so a kinetic energy.
    pub fn has_inertia(&self) -> bool {
        matches!(self, FluidModel::NavierStokes)
    }

    /// True for the creeping-flow engines (no fluid inertia: no density,
    /// no velocity state).
    pub fn is_creeping(&self) -> bool {
        !self.has_inertia()
    }
}

impl std::fmt::Display for FluidModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for FluidModel {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        FluidModel::from_name(s.trim()).ok_or_else(|| {
            format!(
                "\"{s}\" is not a fluid model; the models are {}",
                FluidModel::NAMES.join(", ")
            )
        })
    }
}

/// Everything needed to build a [`super::Model`]; plain data, checked by the
/// scene layer.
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
    /// The fluid model and so its engine.
    pub fluid_model: FluidModel,
    /// Regularization length `ε` of the creeping-flow engine's blob, cm
    /// (`stokes.blob`; read by [`FluidModel::Stokes`] only).
    pub blob: f64,
    /// What holds, pulls and turns the rod's ends (`[ends]`; free by
    /// default: the paper's rod).
    pub ends: Ends,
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
    /// Cells per side of the fluid grid the model allocates: 0 for an
    /// engine without one.
    pub fn fluid_cells(&self) -> usize {
        if self.fluid_model.has_grid() {
            self.grid.n
        } else {
            0
        }
    }

    /// The blob `ε` of the creeping-flow engine, cm (`None` for an engine
    /// without one).
    pub fn stokes_blob(&self) -> Option<f64> {
        (self.fluid_model == FluidModel::Stokes).then_some(self.blob)
    }

    /// The kernel width `c = kernel_cells · h`, cm.
    pub fn kernel_width(&self) -> f64 {
        self.kernel_cells as f64 * self.grid.h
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
        let grid = Grid::new(64, 10.0);
        ModelConfig {
            grid,
            kernel_cells: 1,
            fluid: FluidParams::default(),
            material: RodMaterial::default(),
            geometry: RodGeometry::default(),
            scheme: Scheme::default(),
            fluid_model: FluidModel::NavierStokes,
            blob: crate::stokes::BLOB_PER_KERNEL_WIDTH * grid.h,
            ends: Ends::default(),
        }
    }
}
