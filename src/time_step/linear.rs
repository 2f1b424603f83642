//! The largest stable step of each scheme from its linear stability about
//! the rod's current state (docs/stability.md, "The estimate").
//!
//! The rod's elastic loads are explicit in every scheme. About a state
//! `X`, a small displacement `x` (a shift and a small rotation of every
//! point) changes the loads by `−K x`, `K` the rod's stiffness, and the
//! fluid turns loads into point velocities and spins. An engine's part is
//! its [`Response`]: the motion `R(τ) g` that loads `g` give the points
//! when they act on a fluid at rest for a time `τ`, backward Euler in the
//! viscosity: on the grid `R(τ) = J (ρ/τ − μ L_h)⁻¹ P S`; in creeping flow
//! the mobility, the same for every `τ`. The rod's part is `K`, taken by
//! central differences of the loads the model computes (whatever they
//! hold). For each scheme, written out about a fluid at rest, an
//! eigenvalue of the step reaches the unit circle first at `−1`
//! (docs/stability.md gives the algebra):
//!
//! - `euler` on the grid: `(dt/2) λ(R(dt/2) K) = 1`: fluid inertia for short
//!   steps (`R(τ) ≈ τ J P S / ρ`, `dt = 2/√λ(J P S K / ρ)`), drag for long
//!   ones (`dt = 2/λ(R(∞) K)`), the root between them found by secant;
//! - `midpoint` and `trapezoidal` on the grid: linearized about a fluid at
//!   rest both are the same step (Crank-Nicolson in the viscosity, the
//!   loads at `X + dt/2 J u`, the points moved by the mean of the two
//!   velocities), and its limit is the inertial one at every viscosity,
//!   `dt = 2/√λ(J P S K / ρ)`: the viscous modes that Crank-Nicolson
//!   leaves undamped take up what the rod gives them, and above that step
//!   they grow, slowly when the viscosity is high;
//! - every scheme in creeping flow (no fluid state): `1 − z` and
//!   `1 − z + z²/2` leave the unit disc at `z = dt λ(R K) = 2`.
//!
//! `λ` is the largest eigenvalue of `R(τ) K` (real: `R` symmetric, `K` the
//! Hessian of the elastic energy to leading order), found by power
//! iteration with its Rayleigh quotient `gᵀ R g / gᵀ x`, `g = K x`, which
//! approaches `λ` from below.

use crate::model::engine::Response;
use crate::model::{Model, Scheme};
use crate::rod::{Rod, RodLoads};
use glam::{DMat3, DQuat, DVec3};

/// A vector of the rod's state space: a shift and a small rotation (its
/// axis times its angle) of every point; or, as loads, a force and a
/// torque; or, as a motion, a velocity and a spin.
#[derive(Clone, Debug, PartialEq)]
pub struct Mode {
    /// Per point, cm (or force, or velocity).
    pub shift: Vec<DVec3>,
    /// Per point, rad (or torque, or spin).
    pub turn: Vec<DVec3>,
}

impl Mode {
    /// Zero for `m` points.
    pub fn zeros(m: usize) -> Self {
        Mode {
            shift: vec![DVec3::ZERO; m],
            turn: vec![DVec3::ZERO; m],
        }
    }

    /// `Σ a·b` over shifts and turns: work, of loads against a motion.
    fn dot(&self, other: &Mode) -> f64 {
        let mut s = 0.0;
        for (a, b) in self.shift.iter().zip(&other.shift) {
            s += a.dot(*b);
        }
        for (a, b) in self.turn.iter().zip(&other.turn) {
            s += a.dot(*b);
        }
        s
    }

    /// The norm with the rotations weighted by `length²`.
    fn norm(&self, length: f64) -> f64 {
        let mut s = 0.0;
        for a in &self.shift {
            s += a.length_squared();
        }
        for a in &self.turn {
            s += length * length * a.length_squared();
        }
        s.sqrt()
    }

    fn scale(&mut self, f: f64) {
        for a in self.shift.iter_mut().chain(self.turn.iter_mut()) {
            *a *= f;
        }
    }

    /// True when every number is finite and not all are zero.
    fn usable(&self, length: f64) -> bool {
        let n = self.norm(length);
        n.is_finite() && n > 0.0
    }
}

/// The loads of a rod state as the model computes them (its elastic loads,
/// and whatever else acts on the points).
pub type LoadsFn<'a> = dyn FnMut(&Rod, &mut RodLoads) + 'a;

/// The result of one evaluation of [`LinearEstimate::stable_step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The largest stable step, s (infinite when nothing stiff moves).
    pub step: f64,
    /// Responses computed (each about one fluid solve or pair sum).
    pub responses: usize,
}

/// The power iteration stops when its rate changes by less than this...
const RATE_TOLERANCE: f64 = 1e-3;
/// ... after at least this many iterations ...
const MIN_ITERATIONS: usize = 4;
/// ... or after this many.
const MAX_ITERATIONS: usize = 60;
/// The secant for `euler` stops when `τ λ(τ)` is within this of 1 (in `ln`).
const EULER_TOLERANCE: f64 = 0.02;

/// The scratch and the engine's response of the estimate, sized for one rod.
pub struct LinearEstimate {
    response: Box<dyn Response>,
    scheme: Scheme,
    probe: Rod,
    plus: RodLoads,
    minus: RodLoads,
    mode: Mode,
    loads: Mode,
    motion: Mode,
    /// The warm start, decoded from an earlier evaluation's mode.
    warm: Mode,
    responses: usize,
}

impl LinearEstimate {
    /// For `model`: its engine's [`Response`] and scratch sized for its rod.
    pub fn new(model: &Model) -> Self {
        let rod = model.rod();
        let m = rod.n_points();
        LinearEstimate {
            response: model.response(),
            scheme: model.config().scheme,
            probe: rod.clone(),
            plus: RodLoads::for_rod(rod),
            minus: RodLoads::for_rod(rod),
            mode: Mode::zeros(m),
            loads: Mode::zeros(m),
            motion: Mode::zeros(m),
            warm: Mode::zeros(m),
            responses: 0,
        }
    }

    /// The start of the power iteration: every point shifted and turned by
    /// a fixed pseudo-random amount (every wavelength is in it), plus
    /// the warm start (the mode of an earlier evaluation) when `warm`.
    fn seed(&mut self, length: f64, warm: bool) {
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        for (s, t) in self.mode.shift.iter_mut().zip(self.mode.turn.iter_mut()) {
            *s = DVec3::new(next(), next(), next());
            *t = DVec3::new(next(), next(), next()) / length;
        }
        let n = self.mode.norm(length);
        self.mode.scale(1.0 / n);
        if warm {
            let w = &self.warm;
            let wn = w.norm(length);
            if wn.is_finite() && wn > 0.0 {
                // Mostly the earlier mode, with every other one still in it.
                self.mode.scale(0.1);
                for (a, b) in self.mode.shift.iter_mut().zip(&w.shift) {
                    *a += *b / wn;
                }
                for (a, b) in self.mode.turn.iter_mut().zip(&w.turn) {
                    *a += *b / wn;
                }
            }
        }
    }

    /// `self.loads = K x = −∂g/∂X · x` for `x = self.mode`, by central
    /// differences of `loads` about `rod`.
    fn stiffness(&mut self, rod: &Rod, loads: &mut LoadsFn, length: f64) {
        let eps = 1e-7 * length / self.mode.norm(length);
        for (sign, out) in [(1.0, &mut self.plus), (-1.0, &mut self.minus)] {
            for k in 0..rod.n_points() {
                self.probe.positions[k] = rod.positions[k] + sign * eps * self.mode.shift[k];
                let q = DQuat::from_scaled_axis(sign * eps * self.mode.turn[k]);
                let d = rod.triads[k];
                self.probe.triads[k] = DMat3::from_cols(q * d.x_axis, q * d.y_axis, q * d.z_axis);
            }
            loads(&self.probe, out);
        }
        let f = -0.5 / eps;
        for k in 0..rod.n_points() {
            self.loads.shift[k] = f * (self.plus.force[k] - self.minus.force[k]);
            self.loads.turn[k] = f * (self.plus.torque[k] - self.minus.torque[k]);
        }
    }

    /// The largest eigenvalue of `R(τ) K` about `rod`, 1/s, by power
    /// iteration from the current mode; 0 when nothing moves.
    fn top_rate(&mut self, rod: &Rod, loads: &mut LoadsFn, tau: f64) -> f64 {
        let length = rod.spacing;
        let mut rate = 0.0;
        for i in 0..MAX_ITERATIONS {
            if !self.mode.usable(length) {
                return 0.0;
            }
            self.stiffness(rod, loads, length);
            self.responses += 1;
            let (f, t) = (&self.loads.shift, &self.loads.turn);
            let (u, w) = (&mut self.motion.shift, &mut self.motion.turn);
            self.response.respond(&rod.positions, tau, f, t, u, w);
            let work = self.loads.dot(&self.mode);
            let new = if work > 0.0 {
                self.loads.dot(&self.motion) / work
            } else {
                self.motion.norm(length) / self.mode.norm(length)
            };
            std::mem::swap(&mut self.mode, &mut self.motion);
            let n = self.mode.norm(length);
            if !(n.is_finite() && n > 0.0 && new.is_finite()) {
                return 0.0;
            }
            self.mode.scale(1.0 / n);
            let done = i + 1 >= MIN_ITERATIONS && (new - rate).abs() <= RATE_TOLERANCE * new;
            rate = new;
            if done {
                break;
            }
        }
        rate.max(0.0)
    }

    /// The largest stable step of the scheme about `rod` (with the loads
    /// `loads` computes), starting from `warm` if given: an earlier
    /// evaluation's mode (as [`LinearEstimate::mode_bits`] wrote it; one of
    /// another size is ignored) and step. Allocates nothing.
    pub fn stable_step(
        &mut self,
        rod: &Rod,
        loads: &mut LoadsFn,
        warm: Option<(&[u64], f64)>,
    ) -> Estimate {
        self.responses = 0;
        let warm_mode = warm.is_some_and(|(bits, _)| self.decode_warm(bits));
        self.seed(rod.spacing, warm_mode);
        let step = match self.response.inertial_time() {
            None => 2.0 / self.top_rate(rod, loads, 1.0),
            Some(tiny) => match self.scheme {
                Scheme::Midpoint | Scheme::Trapezoidal => self.inertial_step(rod, loads, tiny),
                Scheme::Euler => {
                    let start = match warm.map(|(_, s)| s).filter(|s| s.is_finite() && *s > 0.0) {
                        Some(s) => s,
                        None => self.inertial_step(rod, loads, tiny),
                    };
                    self.euler_step(rod, loads, start)
                }
            },
        };
        Estimate {
            step: if step.is_nan() { f64::INFINITY } else { step },
            responses: self.responses,
        }
    }

    /// `2/√λ(J P S K / ρ)`: the response over a time `tiny` that only the
    /// fluid's inertia resists, divided by it.
    fn inertial_step(&mut self, rod: &Rod, loads: &mut LoadsFn, tiny: f64) -> f64 {
        2.0 / (self.top_rate(rod, loads, tiny) / tiny).sqrt()
    }

    /// `euler` with a fluid state: the root of `τ λ(R(τ) K) = 1`,
    /// `dt = 2τ`, by secant in `ln τ` from the step `start` (the inertial
    /// step, or the last evaluation's); `τ λ(τ)` grows as `τ²` where
    /// inertia dominates and as `τ` where drag does.
    fn euler_step(&mut self, rod: &Rod, loads: &mut LoadsFn, start: f64) -> f64 {
        if !start.is_finite() {
            return start;
        }
        let mut t0 = 0.5 * start;
        let mut f0 = (t0 * self.top_rate(rod, loads, t0)).ln();
        if !f0.is_finite() {
            return f64::INFINITY;
        }
        if f0.abs() < EULER_TOLERANCE {
            return 2.0 * t0;
        }
        let mut t1 = t0 * (-f0 / 1.5).exp();
        for _ in 0..8 {
            let f1 = (t1 * self.top_rate(rod, loads, t1)).ln();
            if !f1.is_finite() {
                return f64::INFINITY;
            }
            if f1.abs() < EULER_TOLERANCE {
                break;
            }
            let slope = ((f1 - f0) / (t1.ln() - t0.ln())).clamp(0.5, 3.0);
            let t2 = t1 * (-f1 / slope).exp();
            (t0, f0, t1) = (t1, f1, t2);
        }
        2.0 * t1
    }

    /// The stiffest mode the last evaluation found (a warm start for the
    /// next).
    pub fn mode(&self) -> &Mode {
        &self.mode
    }

    /// [`LinearEstimate::mode`] as IEEE-754 bits into `out` (its previous
    /// contents replaced): per point the shift's three components, then
    /// per point the turn's. Allocates nothing once `out` has held a mode.
    pub fn mode_bits(&self, out: &mut Vec<u64>) {
        out.clear();
        for v in self.mode.shift.iter().chain(&self.mode.turn) {
            out.extend([v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]);
        }
    }

    /// Decodes [`LinearEstimate::mode_bits`]'s form into the warm start;
    /// false (and no warm start) when the size does not fit this rod.
    fn decode_warm(&mut self, bits: &[u64]) -> bool {
        let m = self.warm.shift.len();
        if bits.len() != 6 * m {
            return false;
        }
        let v = |i: usize| {
            DVec3::new(
                f64::from_bits(bits[3 * i]),
                f64::from_bits(bits[3 * i + 1]),
                f64::from_bits(bits[3 * i + 2]),
            )
        };
        for k in 0..m {
            self.warm.shift[k] = v(k);
            self.warm.turn[k] = v(m + k);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;
    use crate::model::{FluidModel, ModelConfig};

    fn estimate(config: ModelConfig) -> Estimate {
        let model = Model::new(config);
        let material = config.material;
        let mut e = LinearEstimate::new(&model);
        e.stable_step(model.rod(), &mut |r, l| l.compute(r, &material), None)
    }

    #[test]
    fn creeping_flow_scales_with_the_viscosity_and_euler_equals_midpoint() {
        let mut c = ModelConfig {
            scheme: Scheme::Euler,
            fluid_model: FluidModel::Stokes,
            blob: 0.27,
            ..ModelConfig::default()
        };
        c.fluid.viscosity = 1.0;
        let one = estimate(c).step;
        c.fluid.viscosity = 10.0;
        let ten = estimate(c).step;
        assert!((ten / one - 10.0).abs() < 1e-9 * 10.0, "{one} {ten}");
        c.scheme = Scheme::Midpoint;
        assert_eq!(estimate(c).step, ten);
    }

    #[test]
    fn the_inertial_limit_does_not_depend_on_the_viscosity() {
        // midpoint and trapezoidal: Crank-Nicolson viscosity, the limit is
        // set by the fluid's inertia alone.
        let mut c = ModelConfig {
            scheme: Scheme::Midpoint,
            grid: Grid::new(16, 10.0),
            ..ModelConfig::default()
        };
        c.fluid.viscosity = 0.01;
        let low = estimate(c).step;
        c.fluid.viscosity = 100.0;
        let high = estimate(c).step;
        assert!((high / low - 1.0).abs() < 1e-3, "{low} {high}");
        c.scheme = Scheme::Trapezoidal;
        assert_eq!(estimate(c).step, high);
        // euler: the same inertial limit at low viscosity, a drag limit
        // proportional to μ at high viscosity.
        c.scheme = Scheme::Euler;
        c.fluid.viscosity = 0.001;
        let e = estimate(c).step;
        assert!((e / low - 1.0).abs() < 0.05, "{e} {low}");
        c.fluid.viscosity = 1000.0;
        let a = estimate(c).step;
        c.fluid.viscosity = 10000.0;
        let b = estimate(c).step;
        assert!((b / a - 10.0).abs() < 0.3, "{a} {b}");
    }
}
