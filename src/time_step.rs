//! The time-step policy (`time.step`: a fixed step or `"auto"`) and the
//! estimate of the largest stable step of the explicit rod coupling that
//! `"auto"` and the instability guard's message use.
//!
//! ## The estimate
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

use crate::model::{FluidModel, ModelConfig, Scheme};

/// How the time step is chosen.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum TimeStep {
    /// A fixed step, s.
    Fixed(f64),
    /// `safety ×` the smaller of the elastic estimate and the advective limit,
    /// re-evaluated every step.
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

    /// The step to take next for `config`, given the largest rod point
    /// speed of the last step (the advective limit reads it), s.
    pub fn next(&self, config: &ModelConfig, peak_speed: f64) -> f64 {
        match *self {
            TimeStep::Fixed(dt) => dt,
            TimeStep::Auto { safety } => {
                let length = advective_length(config);
                safety * stable_time_step(config).min(advective_time_step(length, peak_speed))
            }
        }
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
    (drag + (drag * drag + 4.0 * stiffness * mass).sqrt()) / stiffness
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
/// other scheme's estimate for `cfg` is more than twice this one's (the
/// midpoint scheme at high viscosity, euler at low); empty otherwise.
pub fn other_scheme_hint(cfg: &ModelConfig) -> String {
    let this = stable_time_step(cfg);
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
            ..ModelConfig::default()
        };
        c.fluid.viscosity = viscosity;
        c
    }

    #[test]
    fn the_guard_suggests_the_scheme_whose_limit_is_larger() {
        // μ = 100: the midpoint limit hardly grows with μ, euler's does.
        let hint = other_scheme_hint(&config(100.0, Scheme::Midpoint));
        assert!(hint.contains("--set time.scheme=euler"), "{hint}");
        assert!(other_scheme_hint(&config(100.0, Scheme::Euler)).is_empty());
        // μ = 0.01: the midpoint scheme reaches further.
        let hint = other_scheme_hint(&config(0.01, Scheme::Euler));
        assert!(hint.contains("--set time.scheme=midpoint"), "{hint}");
        assert!(other_scheme_hint(&config(0.01, Scheme::Midpoint)).is_empty());
        // The trapezoidal scheme's viscous limit is the shortest.
        let hint = other_scheme_hint(&config(100.0, Scheme::Trapezoidal));
        assert!(hint.contains("--set time.scheme=euler"), "{hint}");
        assert!(other_scheme_hint(&config(0.01, Scheme::Trapezoidal)).is_empty());
    }
}
