//! The largest stable step from the linear stability of each scheme about
//! the rod's current state (docs/stability.md, "The estimate").

use crate::fluid::{Explicit, FluidParams, FluidSolver};
use crate::grid::Grid;
use crate::ib::{Kernel, Stencils};
use crate::model::{FluidModel, ModelConfig, Scheme};
use crate::rod::{Rod, RodLoads};
use crate::stokes::{StokesParams, StokesSolver};
use glam::{DQuat, DVec3};

/// An engine's part in the estimate: how the fluid moves the rod's points
/// under loads.
pub trait Response {
    /// The velocities and spins of the points at `positions` after the
    /// loads `force`, `torque` (those the rod applies to the fluid) have
    /// acted on a fluid at rest for a time `tau` (backward Euler):
    /// `J (ρ/τ − μ L_h)⁻¹ P S` on the grid. An engine without a fluid state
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

    /// True when the fluid carries momentum from one step to the next (the
    /// grid); false when the velocities follow the loads at once (creeping
    /// flow).
    fn carries_momentum(&self) -> bool;
}

/// The immersed boundary engine's response: spread, one fluid solve from
/// rest, interpolate, on a fluid solver of its own.
pub struct GridResponse {
    grid: Grid,
    kernel: Kernel,
    fluid: FluidSolver,
    stencils: Stencils,
}

impl GridResponse {
    /// Sized for `config` with `points` rod points.
    pub fn new(config: &ModelConfig, points: usize) -> Self {
        let kernel = Kernel::new(config.kernel_cells, config.grid.h);
        GridResponse {
            grid: config.grid,
            kernel,
            fluid: FluidSolver::new(
                config.grid,
                FluidParams {
                    advection: false,
                    ..config.fluid
                },
            ),
            stencils: Stencils::new(&kernel, points),
        }
    }
}

impl Response for GridResponse {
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

    fn carries_momentum(&self) -> bool {
        true
    }
}

/// The creeping-flow engine's response: its pair sums.
pub struct StokesResponse {
    solver: StokesSolver,
}

impl StokesResponse {
    /// For `points` points with the given viscosity and blob.
    pub fn new(viscosity: f64, blob: f64, points: usize) -> Self {
        StokesResponse {
            solver: StokesSolver::new(StokesParams { viscosity, blob }, points),
        }
    }
}

impl Response for StokesResponse {
    fn respond(
        &mut self,
        positions: &[DVec3],
        _tau: f64,
        force: &[DVec3],
        torque: &[DVec3],
        velocity: &mut [DVec3],
        spin: &mut [DVec3],
    ) {
        self.solver
            .velocities(positions, force, torque, velocity, spin);
    }

    fn carries_momentum(&self) -> bool {
        false
    }
}

/// The engine's response for `config`.
pub fn response_for(config: &ModelConfig, points: usize) -> Box<dyn Response + Send> {
    match config.fluid_model {
        FluidModel::NavierStokes => Box::new(GridResponse::new(config, points)),
        FluidModel::Stokes { blob } => {
            Box::new(StokesResponse::new(config.fluid.viscosity, blob, points))
        }
    }
}

/// A vector of the rod's state space: a displacement and a small rotation
/// per point.
#[derive(Clone, Debug)]
struct Mode {
    shift: Vec<DVec3>,
    turn: Vec<DVec3>,
}

impl Mode {
    fn zeros(m: usize) -> Self {
        Mode {
            shift: vec![DVec3::ZERO; m],
            turn: vec![DVec3::ZERO; m],
        }
    }

    /// `Σ a·b` over shifts and turns (work, when one is loads and the other a motion).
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

    /// The norm with rotations weighted by `length²`.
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
}

/// The scratch and the engine's response for [`LinearEstimate::stable_step`].
pub struct LinearEstimate {
    response: Box<dyn Response + Send>,
    scheme: Scheme,
    probe: Rod,
    plus: RodLoads,
    minus: RodLoads,
    mode: Mode,
    loads: Mode,
    motion: Mode,
    /// Power iterations of the last evaluation.
    pub iterations: usize,
}

/// The power iteration stops when the rate changes by less than this.
const RATE_TOLERANCE: f64 = 1e-3;
/// At most this many power iterations per rate.
const MAX_ITERATIONS: usize = 60;

impl LinearEstimate {
    /// For the model of `config` with the rod `rod`.
    pub fn new(config: &ModelConfig, rod: &Rod) -> Self {
        let m = rod.n_points();
        LinearEstimate {
            response: response_for(config, m),
            scheme: config.scheme,
            probe: rod.clone(),
            plus: RodLoads::for_rod(rod),
            minus: RodLoads::for_rod(rod),
            mode: Mode::zeros(m),
            loads: Mode::zeros(m),
            motion: Mode::zeros(m),
            iterations: 0,
        }
    }

    /// The start of the power iteration: every point shifted and turned
    /// by a fixed pseudo-random amount (every wavelength).
    fn seed(&mut self, length: f64) {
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
    }

    /// `K v = −∂g/∂X · v` by central differences of `loads` about `rod`.
    fn stiffness(&mut self, rod: &Rod, loads: &mut dyn FnMut(&Rod, &mut RodLoads), length: f64) {
        let norm = self.mode.norm(length);
        let eps = 1e-7 * length / norm;
        for (sign, out) in [(1.0, &mut self.plus), (-1.0, &mut self.minus)] {
            for k in 0..rod.n_points() {
                self.probe.positions[k] = rod.positions[k] + sign * eps * self.mode.shift[k];
                let q = DQuat::from_scaled_axis(sign * eps * self.mode.turn[k]);
                let d = rod.triads[k];
                self.probe.triads[k] =
                    glam::DMat3::from_cols(q * d.x_axis, q * d.y_axis, q * d.z_axis);
            }
            loads(&self.probe, out);
        }
        let f = -0.5 / eps;
        for k in 0..rod.n_points() {
            self.loads.shift[k] = f * (self.plus.force[k] - self.minus.force[k]);
            self.loads.turn[k] = f * (self.plus.torque[k] - self.minus.torque[k]);
        }
    }

    /// The largest rate `λ` of `M(τ) K` about `rod`, by power iteration
    /// from the current mode (the Rayleigh quotient `vᵀK M K v / vᵀK v`).
    pub fn top_rate(
        &mut self,
        rod: &Rod,
        loads: &mut dyn FnMut(&Rod, &mut RodLoads),
        tau: f64,
    ) -> f64 {
        if std::env::var("FULL").is_ok() {
            return self.top_rate_full(rod, loads, tau);
        }
        let length = rod.spacing;
        let mut rate = 0.0;
        let maxit: usize = std::env::var("MAXIT").map(|v| v.parse().unwrap()).unwrap_or(MAX_ITERATIONS);
        let tol: f64 = std::env::var("TOL").map(|v| v.parse().unwrap()).unwrap_or(RATE_TOLERANCE);
        let mut hist = Vec::new();
        for i in 0..maxit {
            self.iterations += 1;
            self.stiffness(rod, loads, length);
            let (f, t) = (&self.loads.shift, &self.loads.turn);
            self.response.respond(
                &rod.positions,
                tau,
                f,
                t,
                &mut self.motion.shift,
                &mut self.motion.turn,
            );
            let work = self.loads.dot(&self.mode);
            let new = if work > 0.0 {
                self.loads.dot(&self.motion) / work
            } else {
                self.motion.norm(length) / self.mode.norm(length)
            };
            std::mem::swap(&mut self.mode, &mut self.motion);
            let n = self.mode.norm(length);
            self.mode.scale(1.0 / n);
            let done = i >= 4 && (new - rate).abs() <= tol * new;
            rate = new;
            hist.push(new);
            if done {
                break;
            }
        }
        if std::env::var("HIST").is_ok() {
            let n = hist.len();
            eprintln!("  tau {tau:.3e}: n {n} first {:.4e} 10 {:.4e} 30 {:.4e} last {:.4e}", hist[0], hist[n.min(10)-1], hist[n.min(30)-1], hist[n-1]);
        }
        rate
    }

    /// As [`LinearEstimate::top_rate`] for the whole map `X → J(X) R(τ) S(X) g(X)`
    /// (base loads spread from moved points included), one-sided differences.
    fn top_rate_full(
        &mut self,
        rod: &Rod,
        loads: &mut dyn FnMut(&Rod, &mut RodLoads),
        tau: f64,
    ) -> f64 {
        let length = rod.spacing;
        let m = rod.n_points();
        let mut base = Mode::zeros(m);
        loads(rod, &mut self.minus);
        self.response.respond(&rod.positions, tau, &self.minus.force, &self.minus.torque, &mut base.shift, &mut base.turn);
        let mut rate = 0.0;
        let mut hist = Vec::new();
        for i in 0..MAX_ITERATIONS * 2 {
            self.iterations += 1;
            let norm = self.mode.norm(length);
            let eps = 1e-7 * length / norm;
            for k in 0..m {
                self.probe.positions[k] = rod.positions[k] + eps * self.mode.shift[k];
                let q = DQuat::from_scaled_axis(eps * self.mode.turn[k]);
                let d = rod.triads[k];
                self.probe.triads[k] = glam::DMat3::from_cols(q * d.x_axis, q * d.y_axis, q * d.z_axis);
            }
            loads(&self.probe, &mut self.plus);
            self.response.respond(&self.probe.positions, tau, &self.plus.force, &self.plus.torque, &mut self.motion.shift, &mut self.motion.turn);
            for k in 0..m {
                self.motion.shift[k] = -(self.motion.shift[k] - base.shift[k]) / eps;
                self.motion.turn[k] = -(self.motion.turn[k] - base.turn[k]) / eps;
            }
            let new = self.motion.norm(length) / norm;
            let sign = self.motion.dot(&self.mode).signum();
            hist.push(sign * new);
            std::mem::swap(&mut self.mode, &mut self.motion);
            let n = self.mode.norm(length);
            self.mode.scale(1.0 / n);
            let done = i >= 8 && (new - rate).abs() <= RATE_TOLERANCE * new;
            rate = new;
            if done {
                break;
            }
        }
        if std::env::var("HIST").is_ok() {
            eprintln!("  tau {tau:.3e}: {:?}", hist.iter().map(|h| format!("{h:.3e}")).collect::<Vec<_>>());
        }
        rate
    }

    /// The largest stable step of the scheme about `rod`, s.
    pub fn stable_step(&mut self, rod: &Rod, loads: &mut dyn FnMut(&Rod, &mut RodLoads)) -> f64 {
        self.iterations = 0;
        self.seed(rod.spacing);
        if !self.response.carries_momentum() {
            // x' = x − dt λ x (euler); 1 − z + z²/2 (midpoint, Heun): z ≤ 2.
            return 2.0 / self.top_rate(rod, loads, 1.0);
        }
        // The inertial response J P S / ρ: the solve over a time far below
        // every viscous time of the grid.
        let tiny = 1e-9;
        let inertial = self.top_rate(rod, loads, tiny) / tiny;
        let inertial_dt = 2.0 / inertial.sqrt();
        match self.scheme {
            Scheme::Midpoint | Scheme::Trapezoidal => inertial_dt,
            Scheme::Euler => {
                // τ λ(τ) = 1 with τ = dt/2; τ λ(τ) grows as τ² (inertial)
                // to τ (viscous): secant in log-log from the inertial step.
                let mut t0 = 0.5 * inertial_dt;
                let mut f0 = (t0 * self.top_rate(rod, loads, t0)).ln();
                let mut t1 = t0 * (-f0 / 1.5).exp();
                for _ in 0..8 {
                    let f1 = (t1 * self.top_rate(rod, loads, t1)).ln();
                    if f1.abs() < 5e-3 {
                        break;
                    }
                    let slope = ((f1 - f0) / (t1.ln() - t0.ln())).clamp(0.5, 3.0);
                    let t2 = t1 * (-f1 / slope).exp();
                    (t0, f0, t1) = (t1, f1, t2);
                }
                2.0 * t1
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::stability::{case_scene, StabilityCase};

    fn cases(path: &str, scheme: Scheme) -> Vec<(StabilityCase, f64, f64)> {
        let text = std::fs::read_to_string(path).expect("map");
        let mut out = Vec::new();
        if path.ends_with(".jsonl") {
            for l in text.lines() {
                let r: crate::study::stability::StabilityRecord =
                    serde_json::from_str(l).expect("row");
                out.push((r.case, r.stable, r.unstable.unwrap_or(f64::INFINITY)));
            }
        } else {
            for l in text.lines() {
                let w: Vec<&str> = l.split_whitespace().collect();
                if w.len() < 8 {
                    continue;
                }
                let Ok(b) = w[0].parse::<f64>() else { continue };
                if !w[3].ends_with('h') {
                    continue;
                }
                let case = StabilityCase {
                    modulus: b,
                    viscosity: w[1].parse().unwrap(),
                    grid: w[2].parse().unwrap(),
                    kernel_cells: w[3].trim_end_matches('h').parse().unwrap(),
                    scheme,
                    stokes: false,
                    ring: false,
                };
                out.push((case, w[5].parse().unwrap(), w[6].parse().unwrap()));
            }
        }
        out
    }

    #[test]
    #[ignore]
    fn prototype_against_the_maps() {
        let only: Option<usize> = std::env::var("GRID").ok().map(|g| g.parse().unwrap());
        for (path, scheme) in [
            ("assets/studies/stability-map.txt", Scheme::Euler),
            ("assets/studies/stability-map-midpoint.jsonl", Scheme::Midpoint),
            ("assets/studies/stability-map-trapezoidal.jsonl", Scheme::Trapezoidal),
        ] {
            if let Ok(s) = std::env::var("SCHEME") {
                if s != scheme.name() {
                    continue;
                }
            }
            for (case, stable, unstable) in cases(path, scheme) {
                if only.is_some_and(|g| g != case.grid) {
                    continue;
                }
                if let Ok(b) = std::env::var("B") {
                    if b.parse::<f64>().unwrap() != case.modulus { continue; }
                }
                if let Ok(b) = std::env::var("MU") {
                    if b.parse::<f64>().unwrap() != case.viscosity { continue; }
                }
                if let Ok(b) = std::env::var("C") {
                    if b.parse::<usize>().unwrap() != case.kernel_cells { continue; }
                }
                let scene = case_scene(&case, 1.0).unwrap();
                let model = crate::model::Model::new(scene.model);
                let mat = scene.model.material;
                let mut est = LinearEstimate::new(&scene.model, model.rod());
                let t = std::time::Instant::now();
                let dt = est.stable_step(model.rod(), &mut |r, l| l.compute(r, &mat));
                eprintln!(
                    "{:>11} {:>6} {:>7} {:>3} {}h  linear {:.3e}  stable {:.3e} unstable {:.3e}  stable/linear {:.2}  ({} it, {:.1} s)",
                    scheme.name(),
                    case.modulus,
                    case.viscosity,
                    case.grid,
                    case.kernel_cells,
                    dt,
                    stable,
                    unstable,
                    stable / dt,
                    est.iterations,
                    t.elapsed().as_secs_f64()
                );
            }
        }
    }
}

#[cfg(test)]
mod explore {
    use crate::model::Model;
    use crate::study::stability::{case_scene, StabilityCase};
    use crate::model::Scheme;

    /// Steps a case at fixed dt; prints max E/E0 and when it first exceeded 1 + tol.
    #[test]
    #[ignore]
    fn energy_budget_of_probes() {
        let var = |k: &str, d: &str| std::env::var(k).unwrap_or(d.to_string());
        let case = StabilityCase {
            modulus: var("B", "54").parse().unwrap(),
            viscosity: var("MU", "0.001").parse().unwrap(),
            grid: var("GRID", "32").parse().unwrap(),
            kernel_cells: var("C", "1").parse().unwrap(),
            scheme: Scheme::from_name(&var("SCHEME", "euler")).unwrap(),
            stokes: var("STOKES", "0") == "1",
            ring: var("RING", "0") == "1",
        };
        let steps: usize = var("STEPS", "300").parse().unwrap();
        for dt in var("DTS", "0.01").split(',').map(|s| s.parse::<f64>().unwrap()) {
            let mut scene = case_scene(&case, dt).unwrap();
            if let Ok(t) = std::env::var("TWIST") {
                scene.model.material.intrinsic.z = t.parse().unwrap();
            }
            if std::env::var("NOADV").is_ok() {
                scene.model.fluid.advection = false;
            }
            let mut m = Model::new(scene.model);
            let e = |m: &Model| m.elastic_energy().total() + m.kinetic_energy().unwrap_or(0.0);
            let e0 = e(&m);
            let mut max: f64 = 1.0;
            let mut first = [None; 4];
            let mut kin = Vec::new();
            let (mut wmax, mut umax) = (0.0f64, 0.0f64);
            let tols = [1e-6, 1e-4, 1e-2, 1.0];
            for n in 0..steps {
                m.step(dt);
                let r = e(&m) / e0;
                if !r.is_finite() {
                    max = f64::INFINITY;
                    break;
                }
                max = max.max(r);
                let w = m.point_spins().iter().map(|w| w.length()).fold(0.0, f64::max);
                let (wk, wi) = m.point_spins().iter().enumerate().map(|(i, w)| (w.length(), i)).fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
                let u = m.point_velocities().iter().map(|w| w.length()).fold(0.0, f64::max);
                let _ = wk;
                wmax = wmax.max(w * dt);
                umax = umax.max(u * dt / m.config().grid.h);
                if first[0].is_none() && (n % 5 == 0) { kin.push(format!("{}:{:.2}/{:.2}@{}", n, w * dt, u * dt / m.config().grid.h, wi)); }
                for (f, t) in first.iter_mut().zip(tols) {
                    if f.is_none() && r > 1.0 + t {
                        *f = Some(n + 1);
                    }
                }
            }
            eprintln!(
                "{:?} dt {dt:.4e}: max E/E0 {max:.6}, first above 1+1e-6/1e-4/1e-2/1: {:?}, stretch err {:.2e}",
                case.scheme, first, crate::diagnostics::diagnostics(m.rod(), m.loads(), m.config().material.intrinsic.z, m.kernel().width, false).stretch_error
            );
            eprintln!("  max W dt {wmax:.3}  max U dt/h {umax:.3}");
            if std::env::var("TRACE").is_ok() { eprintln!("  W dt / U dt/h: {}", kin.join(" ")); }
        }
    }
}

#[cfg(test)]
mod explore_state {
    use super::LinearEstimate;
    use crate::model::{Model, Scheme};
    use crate::study::stability::{case_scene, StabilityCase};

    /// Runs a case at a small fixed step and evaluates the linear estimate along the way.
    #[test]
    #[ignore]
    fn estimate_along_a_run() {
        let var = |k: &str, d: &str| std::env::var(k).unwrap_or(d.to_string());
        let case = StabilityCase {
            modulus: var("B", "54").parse().unwrap(),
            viscosity: var("MU", "0.001").parse().unwrap(),
            grid: var("GRID", "32").parse().unwrap(),
            kernel_cells: var("C", "1").parse().unwrap(),
            scheme: Scheme::from_name(&var("SCHEME", "euler")).unwrap(),
            stokes: var("STOKES", "0") == "1",
            ring: var("RING", "0") == "1",
        };
        let dt: f64 = var("DT", "0.005").parse().unwrap();
        let every: usize = var("EVERY", "20").parse().unwrap();
        let steps: usize = var("STEPS", "300").parse().unwrap();
        let scene = case_scene(&case, dt).unwrap();
        let mut m = Model::new(scene.model);
        let mat = scene.model.material;
        let mut est = LinearEstimate::new(&scene.model, m.rod());
        for n in 0..=steps {
            if n % every == 0 {
                let rod = m.rod().clone();
                let d = est.stable_step(&rod, &mut |r, l| l.compute(r, &mat));
                let w = m.point_spins().iter().map(|w| w.length()).fold(0.0, f64::max);
                let u = m.point_velocities().iter().map(|w| w.length()).fold(0.0, f64::max);
                let st = crate::diagnostics::stretch_error(m.loads());
                eprintln!("t {:.3}: linear {d:.3e}  max|U| {u:.3e} max|W| {w:.3e} stretch {st:.2e}  E {:.4e}", m.time(), m.elastic_energy().total() + m.kinetic_energy().unwrap_or(0.0));
            }
            m.step(dt);
        }
    }
}

#[cfg(test)]
mod explore_step {
    use crate::model::{Model, ModelState, Scheme};
    use crate::study::stability::{case_scene, StabilityCase};
    use glam::{DMat3, DQuat, DVec3};

    struct Dir {
        dx: Vec<DVec3>,
        dth: Vec<DVec3>,
        du: [Vec<f64>; 3],
    }

    fn apply(base: &ModelState, d: &Dir, eps: f64) -> ModelState {
        let mut s = base.clone();
        for k in 0..s.positions.len() {
            s.positions[k] += eps * d.dx[k];
            let q = DQuat::from_scaled_axis(eps * d.dth[k]);
            let t = s.triads[k];
            s.triads[k] = DMat3::from_cols(q * t.x_axis, q * t.y_axis, q * t.z_axis);
        }
        for c in 0..3 {
            for (u, v) in s.fluid[c].iter_mut().zip(&d.du[c]) {
                *u += eps * v;
            }
        }
        s
    }

    fn diff(a: &ModelState, b: &ModelState, eps: f64) -> Dir {
        let m = a.positions.len();
        let mut d = Dir { dx: vec![DVec3::ZERO; m], dth: vec![DVec3::ZERO; m], du: [vec![], vec![], vec![]] };
        for k in 0..m {
            d.dx[k] = (a.positions[k] - b.positions[k]) / eps;
            let r = a.triads[k] * b.triads[k].transpose();
            let w = DVec3::new(r.y_axis.z - r.z_axis.y, r.z_axis.x - r.x_axis.z, r.x_axis.y - r.y_axis.x) * 0.5;
            d.dth[k] = w / eps;
        }
        for c in 0..3 {
            d.du[c] = a.fluid[c].iter().zip(&b.fluid[c]).map(|(x, y)| (x - y) / eps).collect();
        }
        d
    }

    fn norm(d: &Dir, ds: f64, wu: f64) -> f64 {
        let mut s = 0.0;
        for k in 0..d.dx.len() {
            s += d.dx[k].length_squared() + ds * ds * d.dth[k].length_squared();
        }
        for c in 0..3 {
            s += wu * d.du[c].iter().map(|v| v * v).sum::<f64>();
        }
        s.sqrt()
    }

    /// Power iteration of the linearized step of the model at the state
    /// reached after PRE steps of DT; prints the growth per iteration and where
    /// the mode sits.
    #[test]
    #[ignore]
    fn linearized_step() {
        let var = |k: &str, d: &str| std::env::var(k).unwrap_or(d.to_string());
        let case = StabilityCase {
            modulus: var("B", "54").parse().unwrap(),
            viscosity: var("MU", "0.001").parse().unwrap(),
            grid: var("GRID", "32").parse().unwrap(),
            kernel_cells: var("C", "1").parse().unwrap(),
            scheme: Scheme::from_name(&var("SCHEME", "trapezoidal")).unwrap(),
            stokes: false,
            ring: false,
        };
        let dt: f64 = var("DT", "0.06").parse().unwrap();
        let pre: usize = var("PRE", "5").parse().unwrap();
        let iters: usize = var("ITERS", "40").parse().unwrap();
        let mut scene = case_scene(&case, dt).unwrap();
        scene.model.fluid.advection = false;
        if let Ok(t) = std::env::var("TWIST") {
            scene.model.material.intrinsic.z = t.parse().unwrap();
        }
        let mut m = Model::new(scene.model);
        for _ in 0..pre {
            m.step(dt);
        }
        let base = m.state();
        m.step(dt);
        let base1 = m.state();
        let ds = m.rod().spacing;
        let g = m.config().grid;
        let wu = dt * dt * g.cell_volume() / (m.kernel().width.powi(3));
        let n = base.positions.len();
        let mut seed = 12345u64;
        let mut d = Dir {
            dx: (0..n).map(|_| DVec3::new(crate::testing::lcg(&mut seed) - 0.5, crate::testing::lcg(&mut seed) - 0.5, crate::testing::lcg(&mut seed) - 0.5)).collect(),
            dth: (0..n).map(|_| DVec3::new(crate::testing::lcg(&mut seed) - 0.5, crate::testing::lcg(&mut seed) - 0.5, crate::testing::lcg(&mut seed) - 0.5) / ds).collect(),
            du: [vec![0.0; g.cell_count()], vec![0.0; g.cell_count()], vec![0.0; g.cell_count()]],
        };
        let mut growth = Vec::new();
        for _ in 0..iters {
            let nd = norm(&d, ds, wu);
            let eps = 1e-8 / nd;
            let s = apply(&base, &d, eps);
            assert!(m.restore(&s));
            m.step(dt);
            let out = m.state();
            let nd2 = diff(&out, &base1, eps);
            let g2 = norm(&nd2, ds, wu);
            growth.push(g2);
            d = nd2;
            let f = 1.0 / g2;
            for v in d.dx.iter_mut().chain(d.dth.iter_mut()) { *v *= f; }
            for c in 0..3 { for v in d.du[c].iter_mut() { *v *= f; } }
        }
        eprintln!("growth: {:?}", growth.iter().map(|g| format!("{g:.3}")).collect::<Vec<_>>());
        // Where is the mode: rod part per point.
        let prof: Vec<String> = (0..n).step_by(4).map(|k| format!("{k}:{:.2}/{:.2}", d.dx[k].length() * 100.0, d.dth[k].length() * ds * 100.0)).collect();
        let rod: f64 = norm(&Dir { dx: d.dx.clone(), dth: d.dth.clone(), du: [vec![], vec![], vec![]] }, ds, wu);
        eprintln!("rod part {rod:.3}; per point (x100) dx/ds*dth: {}", prof.join(" "));
        // sign pattern along the rod (shift) of the top point
        let kmax = (0..n).max_by(|a, b| (d.dx[*a].length() + ds * d.dth[*a].length()).partial_cmp(&(d.dx[*b].length() + ds * d.dth[*b].length())).unwrap()).unwrap();
        eprintln!("max at point {kmax}: dx {:?} dth {:?}", d.dx[kmax], d.dth[kmax] * ds);
    }
}

#[cfg(test)]
mod explore_auto {
    use crate::model::Scheme;
    use crate::study::stability::{probe, Probe, StabilityCase};

    #[test]
    #[ignore]
    fn auto_probes() {
        let var = |k: &str, d: &str| std::env::var(k).unwrap_or(d.to_string());
        let steps: u64 = var("STEPS", "300").parse().unwrap();
        for spec in var("CASES", "euler:54:0.001:32:1").split(',') {
            let w: Vec<&str> = spec.split(':').collect();
            let case = StabilityCase {
                scheme: Scheme::from_name(w[0]).unwrap(),
                modulus: w[1].parse().unwrap(),
                viscosity: w[2].parse().unwrap(),
                grid: w[3].parse().unwrap(),
                kernel_cells: w[4].parse().unwrap(),
                stokes: w.get(5).is_some_and(|s| *s == "stokes"),
                ring: w.get(5).is_some_and(|s| *s == "ring"),
            };
            for f in var("FACTORS", "1").split(',').map(|f| f.parse::<f64>().unwrap()) {
                let t = std::time::Instant::now();
                let ok = probe(&case, Probe::Auto(f), steps).unwrap();
                eprintln!("{spec} auto x{f}: {}  ({:.1} s)", if ok { "sound" } else { "UNSOUND" }, t.elapsed().as_secs_f64());
            }
        }
    }
}

#[cfg(test)]
mod explore_policy {
    use crate::model::{Model, Scheme};
    use crate::study::stability::{case_scene, StabilityCase};
    use crate::time_step::{StepPolicy, TimeStep};

    #[test]
    #[ignore]
    fn policy_cost() {
        let var = |k: &str, d: &str| std::env::var(k).unwrap_or(d.to_string());
        let w: Vec<String> = var("CASE", "euler:54:100:32:1").split(':').map(|s| s.to_string()).collect();
        let case = StabilityCase {
            scheme: Scheme::from_name(&w[0]).unwrap(),
            modulus: w[1].parse().unwrap(),
            viscosity: w[2].parse().unwrap(),
            grid: w[3].parse().unwrap(),
            kernel_cells: w[4].parse().unwrap(),
            stokes: w.get(5).is_some_and(|s| s == "stokes"),
            ring: w.get(5).is_some_and(|s| s == "ring"),
        };
        let steps: u64 = var("STEPS", "600").parse().unwrap();
        let mut scene = case_scene(&case, 1.0).unwrap();
        if let Ok(t) = std::env::var("TWIST") { scene.model.material.intrinsic.z = t.parse().unwrap(); }
        let mut m = Model::new(scene.model);
        let mut p = StepPolicy::default();
        let step = TimeStep::auto();
        let t0 = std::time::Instant::now();
        let mut evals = 0;
        let mut last_at = u64::MAX;
        let mut cuts = 0;
        let mut last_frac = 1.0;
        for _ in 0..steps {
            let dt = p.next(&step, &m);
            let e = p.estimate().unwrap();
            if e.at_step != last_at { evals += 1; last_at = e.at_step; if evals < 40 || evals % 20 == 0 { eprintln!("  step {} t {:.3}: estimate {:.4e} interval {} responses {}", m.steps(), m.time(), e.stable(), e.interval, p.responses()); } }
            m.step(dt);
            let en = m.elastic_energy().total() + m.kinetic_energy().unwrap_or(0.0);
            p.observe(en);
            let f = p.estimate().unwrap().fraction();
            if f < last_frac { cuts += 1; eprintln!("  cut at step {} t {:.3}: fraction {f}", m.steps(), m.time()); }
            last_frac = f;
        }
        eprintln!("{steps} steps to t {:.3}: {evals} evaluations, {} responses, {cuts} cuts, {:.1} s", m.time(), p.responses(), t0.elapsed().as_secs_f64());
    }
}

#[cfg(test)]
mod explore_stokes {
    use super::LinearEstimate;
    use crate::model::{Model, Scheme};
    use crate::study::stability::{case_scene, StabilityCase};

    #[test]
    #[ignore]
    fn stokes_full_vs_k() {
        let var = |k: &str, d: &str| std::env::var(k).unwrap_or(d.to_string());
        for b in [54.0, 540.0] {
            for twist in [None, Some(0.0)] {
                let case = StabilityCase { modulus: b, viscosity: 1.0, grid: 32, kernel_cells: var("C", "1").parse().unwrap(), scheme: Scheme::Euler, stokes: true, ring: false };
                let mut scene = case_scene(&case, 1.0).unwrap();
                if let Some(t) = twist { scene.model.material.intrinsic.z = t; }
                let m = Model::new(scene.model);
                let mat = scene.model.material;
                for full in [false, true] {
                    if full { std::env::set_var("FULL", "1"); } else { std::env::remove_var("FULL"); }
                    let mut est = LinearEstimate::new(&scene.model, m.rod());
                    let dt = est.stable_step(m.rod(), &mut |r, l| l.compute(r, &mat));
                    eprintln!("b {b} twist {twist:?} full {full}: dt {dt:.4e}");
                }
            }
        }
    }
}
