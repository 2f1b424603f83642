//! `ibrod calibrate`: the drag of a straight rod in both engines, and the
//! blob `ε` at which the creeping-flow rod is the immersed boundary rod
//! (docs/stokes.md, "Calibration").
//!
//! A straight rod of `M` points, held still, carries uniform nodal loads:
//! a force `f ds` across its axis, a force `f ds` along it, or a torque
//! `n ds` about it. Its mean velocity `Ū` (or spin `W̄`) per unit load is
//! its mobility. The immersed boundary rod is measured in the periodic
//! box, where the mean fluid velocity grows under a net force: the rod's
//! velocity is taken relative to it, which is Hasimoto's periodic Stokes
//! flow (the steady state of the unsteady Stokes solve without advection,
//! reached after a few viscous times of the box). The periodic images slow
//! the rod by `O(1/Lb)` (Hasimoto 1959), so boxes of several sides at the
//! same `h` and `c` give the unbounded mobility by the least-squares fit
//! `m(Lb) = m∞ - C / Lb`. The creeping-flow rod's mobilities are the
//! pairwise sums of the same loads; the blob is fitted to the sideways
//! mobility `m∞`.

use crate::fluid::stokes_box::StokesBox;
use crate::fluid::{Explicit, FluidParams, FluidSolver};
use crate::grid::Grid;
use crate::ib::{Kernel, Stencils};
use crate::rod::initial::perturbed_straight;
use crate::stokes::{StokesParams, StokesSolver};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// What to measure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrateOptions {
    /// Viscosity `μ`, g/(cm s).
    pub viscosity: f64,
    /// Rod length `L`, cm.
    pub length: f64,
    /// Rod points `M`.
    pub points: usize,
    /// Mesh width `h`, cm (the same in every box).
    pub mesh_width: f64,
    /// Kernel width `c / h`.
    pub kernel_cells: usize,
    /// Sides of the periodic boxes, cm; each must be an even number of
    /// mesh widths.
    pub boxes: Vec<f64>,
    /// Steps of the unsteady Stokes solve to the steady state.
    pub steps: usize,
    /// Its time step in a 10 cm box, s; it grows as `Lb²` with the box (the
    /// slowest mode's viscous time), so that every box is as steady after
    /// the same number of steps.
    pub dt: f64,
}

impl Default for CalibrateOptions {
    /// The paper's rod at μ = 100 with `c = h` of the 64³ grid on the
    /// 10 cm box, in boxes of 10 to 40 cm (64³ to 256³).
    fn default() -> Self {
        CalibrateOptions {
            viscosity: 100.0,
            length: 6.0,
            points: 120,
            mesh_width: 10.0 / 64.0,
            kernel_cells: 1,
            boxes: vec![10.0, 15.0, 20.0, 30.0, 40.0],
            steps: 40,
            dt: 0.05,
        }
    }
}

/// The three mobilities of the straight rod.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Mobilities {
    /// Mean velocity across the axis per force per length, cm/s per dyn/cm.
    pub sideways: f64,
    /// Mean velocity along the axis per force per length.
    pub axial: f64,
    /// Mean spin about the axis per torque per length, 1/s per dyn.
    pub spin: f64,
}

impl Mobilities {
    /// `(μ m⊥, μ m∥, μ m_r)`: the mobilities in units of `1/μ`, which is
    /// how they scale in Stokes flow.
    pub fn scaled(&self, viscosity: f64) -> Mobilities {
        Mobilities {
            sideways: self.sideways * viscosity,
            axial: self.axial * viscosity,
            spin: self.spin * viscosity,
        }
    }
}

/// The immersed boundary rod in one box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxDrag {
    /// Box side `Lb`, cm.
    pub side: f64,
    /// Cells per side.
    pub grid: usize,
    /// Its mobilities.
    pub mobilities: Mobilities,
    /// Largest relative change of a mobility over the last quarter of the
    /// steps (how steady the state is).
    pub unsteadiness: f64,
}

/// The result of [`calibrate`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The options measured.
    pub options: CalibrateOptions,
    /// Kernel width `c`, cm.
    pub kernel_width: f64,
    /// The immersed boundary rod in each box.
    pub boxes: Vec<BoxDrag>,
    /// The unbounded immersed boundary mobilities, `m∞` of the fit.
    pub unbounded: Mobilities,
    /// Largest relative residual of the fits `m(Lb) = m∞ - C / Lb`.
    pub fit_residual: f64,
    /// The blob at which the creeping-flow rod's sideways mobility is `m∞`, cm.
    pub blob: f64,
    /// `ε / c`.
    pub blob_per_kernel_width: f64,
    /// The creeping-flow rod's mobilities at that blob.
    pub stokes: Mobilities,
    /// The blob at which the creeping-flow rod's spin mobility is the
    /// unbounded immersed boundary rod's, cm: a rod that spins as the
    /// immersed boundary rod does (its translation then differs).
    pub spin_blob: f64,
    /// The creeping-flow rod's mobilities at `spin_blob`.
    pub stokes_spin_matched: Mobilities,
    /// True when SIGINT or SIGTERM stopped the measurement: `boxes` are the
    /// boxes that finished, and the fit is of those alone.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub interrupted: bool,
}

/// Loads of one of the three cases: uniform nodal force or torque.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Load {
    Sideways,
    Axial,
    Spin,
}

impl Load {
    const ALL: [Load; 3] = [Load::Sideways, Load::Axial, Load::Spin];

    /// `(g, m)` per point for a unit load per length over spacing `ds`.
    fn nodal(self, ds: f64) -> (DVec3, DVec3) {
        match self {
            Load::Sideways => (DVec3::X * ds, DVec3::ZERO),
            Load::Axial => (DVec3::Z * ds, DVec3::ZERO),
            Load::Spin => (DVec3::ZERO, DVec3::Z * ds),
        }
    }

    /// The mobility of this case from the mean velocity and spin.
    fn of(self, u: DVec3, w: DVec3) -> f64 {
        match self {
            Load::Sideways => u.x,
            Load::Axial => u.z,
            Load::Spin => w.z,
        }
    }

    fn set(self, m: &mut Mobilities, v: f64) {
        match self {
            Load::Sideways => m.sideways = v,
            Load::Axial => m.axial = v,
            Load::Spin => m.spin = v,
        }
    }
}

fn mean(v: &[DVec3]) -> DVec3 {
    v.iter().copied().sum::<DVec3>() / v.len().max(1) as f64
}

/// The straight rod along z, centred at `centre`.
fn rod_points(o: &CalibrateOptions, centre: DVec3) -> (Vec<DVec3>, f64) {
    let rod = perturbed_straight(o.length, o.points, 0.0, centre);
    (rod.positions, rod.spacing)
}

/// The immersed boundary rod's mobilities in the box of side `side`.
pub fn box_drag(o: &CalibrateOptions, side: f64) -> BoxDrag {
    let n = (side / o.mesh_width).round() as usize;
    let grid = Grid::new(n, side);
    let kernel = Kernel::new(o.kernel_cells, grid.h);
    let (x, ds) = rod_points(o, DVec3::splat(side / 2.0));
    let m = x.len();
    let mut stencils = Stencils::new(&grid, &kernel, m);
    stencils.update(&grid, &kernel, &x);
    let params = FluidParams {
        density: 1.0,
        viscosity: o.viscosity,
        advection: false,
    };
    let mut out = BoxDrag {
        side,
        grid: n,
        mobilities: Mobilities::default(),
        unsteadiness: 0.0,
    };
    let (mut u, mut w) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
    for load in Load::ALL {
        let (g, t) = load.nodal(ds);
        let (force, torque) = (vec![g; m], vec![t; m]);
        let mut fluid = FluidSolver::new(grid, params);
        let mut history = Vec::with_capacity(o.steps);
        let dt = o.dt * (side / 10.0).powi(2);
        for _ in 0..o.steps {
            if crate::interrupt::requested() {
                break;
            }
            fluid.transform_explicit_and_solve(dt, Explicit::Euler, |i, plane| {
                stencils.spread_plane(&grid, &force, &torque, i, plane)
            });
            fluid.transform_velocity();
            stencils.interpolate(&grid, fluid.velocity(), &mut u, &mut w);
            let s = fluid.velocity().sums();
            let mean_flow = DVec3::from_array(s) / grid.cell_count() as f64;
            history.push(load.of(mean(&u) - mean_flow, mean(&w)));
        }
        let last = history.last().copied().unwrap_or(f64::NAN);
        let from = history.len() * 3 / 4;
        let change = history[from.min(history.len().saturating_sub(1))..]
            .iter()
            .map(|v| ((v - last) / last).abs())
            .fold(0.0, f64::max);
        out.unsteadiness = out.unsteadiness.max(change);
        load.set(&mut out.mobilities, last);
    }
    out
}

/// The rod's mobilities in the periodic box of side `side` from one solve
/// of the steady Stokes equations on the grid (`fluid.model =
/// "stokes-periodic"`): the steady state [`box_drag`] approaches, relative
/// to the mean flow, which the steady solve holds at zero.
pub fn periodic_drag(o: &CalibrateOptions, side: f64) -> Mobilities {
    let n = (side / o.mesh_width).round() as usize;
    let grid = Grid::new(n, side);
    let kernel = Kernel::new(o.kernel_cells, grid.h);
    let (x, ds) = rod_points(o, DVec3::splat(side / 2.0));
    let m = x.len();
    let mut stencils = Stencils::new(&grid, &kernel, m);
    stencils.update(&grid, &kernel, &x);
    let mut solver = StokesBox::new(grid, o.viscosity);
    let mut out = Mobilities::default();
    let (mut u, mut w) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
    for load in Load::ALL {
        let (g, t) = load.nodal(ds);
        stencils.spread(&grid, &vec![g; m], &vec![t; m], solver.clear_force());
        solver.transform_and_solve();
        solver.transform_velocity();
        stencils.interpolate(&grid, solver.velocity(), &mut u, &mut w);
        load.set(&mut out, load.of(mean(&u), mean(&w)));
    }
    out
}

/// The creeping-flow rod's mobilities with blob `blob`.
pub fn stokes_drag(o: &CalibrateOptions, blob: f64) -> Mobilities {
    let (x, ds) = rod_points(o, DVec3::ZERO);
    let m = x.len();
    let mut solver = StokesSolver::new(
        StokesParams {
            viscosity: o.viscosity,
            blob,
        },
        m,
    );
    let mut out = Mobilities::default();
    let (mut u, mut w) = (vec![DVec3::ZERO; m], vec![DVec3::ZERO; m]);
    for load in Load::ALL {
        let (g, t) = load.nodal(ds);
        solver.velocities(&x, &vec![g; m], &vec![t; m], &mut u, &mut w);
        load.set(&mut out, load.of(mean(&u), mean(&w)));
    }
    out
}

/// `(m∞, C)` of the least-squares fit `m = m∞ - C / L` and the largest
/// relative residual.
fn inverse_length_fit(samples: &[(f64, f64)]) -> (f64, f64, f64) {
    if samples.len() < 2 {
        let v = samples.first().map_or(f64::NAN, |s| s.1);
        return (v, 0.0, 0.0);
    }
    let n = samples.len() as f64;
    let xs: Vec<f64> = samples.iter().map(|(l, _)| -1.0 / l).collect();
    let (mx, my) = (
        xs.iter().sum::<f64>() / n,
        samples.iter().map(|s| s.1).sum::<f64>() / n,
    );
    let (sxy, sxx) = xs
        .iter()
        .zip(samples)
        .fold((0.0, 0.0), |(a, b), (x, (_, y))| {
            (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
        });
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let residual = xs
        .iter()
        .zip(samples)
        .map(|(x, (_, y))| ((intercept + slope * x - y) / y).abs())
        .fold(0.0, f64::max);
    (intercept, slope, residual)
}

/// The blob whose sideways mobility is `target`, by bisection in `ln ε`
/// (the mobility falls as the blob grows).
pub fn matching_blob(o: &CalibrateOptions, target: f64, around: f64) -> f64 {
    matching(o, target, around, |m| m.sideways)
}

/// The blob `ε` (cm) at which the creeping-flow rod's spin mobility about
/// its axis is `target`: the blob fitted to rotation rather than to
/// translation (both fall as `ε` grows), bisected in `ln ε` from `around`.
pub fn matching_spin_blob(o: &CalibrateOptions, target: f64, around: f64) -> f64 {
    matching(o, target, around, |m| m.spin)
}

fn matching(
    o: &CalibrateOptions,
    target: f64,
    around: f64,
    of: impl Fn(&Mobilities) -> f64,
) -> f64 {
    let (mut lo, mut hi) = ((around / 100.0).ln(), (around * 100.0).ln());
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if of(&stokes_drag(o, mid.exp())) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (0.5 * (lo + hi)).exp()
}

/// Measures the immersed boundary rod in every box, fits the unbounded
/// mobilities and the blob (module docs). `log` is told each box.
pub fn calibrate(o: &CalibrateOptions, log: &mut dyn FnMut(&BoxDrag)) -> Calibration {
    let c = o.kernel_cells as f64 * o.mesh_width;
    let mut boxes = Vec::new();
    for &side in &o.boxes {
        let b = box_drag(o, side);
        // A box a signal cut short is not a measurement.
        if crate::interrupt::requested() {
            break;
        }
        log(&b);
        boxes.push(b);
    }
    let mut unbounded = Mobilities::default();
    let mut fit_residual: f64 = 0.0;
    for load in Load::ALL {
        let samples: Vec<(f64, f64)> = boxes
            .iter()
            .map(|b| {
                let m = b.mobilities;
                let v = match load {
                    Load::Sideways => m.sideways,
                    Load::Axial => m.axial,
                    Load::Spin => m.spin,
                };
                (b.side, v)
            })
            .collect();
        let (inf, _, residual) = inverse_length_fit(&samples);
        load.set(&mut unbounded, inf);
        fit_residual = fit_residual.max(residual);
    }
    let blob = matching_blob(o, unbounded.sideways, c);
    let spin_blob = matching_spin_blob(o, unbounded.spin, c);
    Calibration {
        options: o.clone(),
        kernel_width: c,
        boxes,
        unbounded,
        fit_residual,
        blob,
        blob_per_kernel_width: blob / c,
        stokes: stokes_drag(o, blob),
        spin_blob,
        stokes_spin_matched: stokes_drag(o, spin_blob),
        interrupted: crate::interrupt::requested(),
    }
}

impl Calibration {
    /// The table for the terminal: mobilities in units of `1/μ` (cm²/s per
    /// g/(cm s) …), so that they read the same at any viscosity.
    pub fn text(&self) -> String {
        let o = &self.options;
        let mu = o.viscosity;
        let mut s = format!(
            "calibration: straight rod, L = {} cm, {} points, c = {} cm ({}h, h = {} cm), μ = {mu}; mobilities × μ (sideways, axial: per unit force per length; spin: per unit torque per length, 1/cm²)\n",
            o.length, o.points, self.kernel_width, o.kernel_cells, o.mesh_width
        );
        s += "  engine                       sideways      axial         spin\n";
        for b in &self.boxes {
            let m = b.mobilities.scaled(mu);
            s += &format!(
                "  IB, box {:>5} cm ({:>3}³)     {:<12.6}  {:<12.6}  {:<12.6}  (steady to {:.1e})\n",
                b.side, b.grid, m.sideways, m.axial, m.spin, b.unsteadiness
            );
        }
        let inf = self.unbounded.scaled(mu);
        s += &format!(
            "  IB, unbounded (fit m∞ - C/Lb) {:<12.6}  {:<12.6}  {:<12.6}  (largest residual {:.1e})\n",
            inf.sideways, inf.axial, inf.spin, self.fit_residual
        );
        let st = self.stokes.scaled(mu);
        s += &format!(
            "  Stokes, ε = {:.5} cm         {:<12.6}  {:<12.6}  {:<12.6}\n",
            self.blob, st.sideways, st.axial, st.spin
        );
        if let Some(first) = self.boxes.first() {
            let m = first.mobilities;
            let share = |box_m: f64, inf: f64| 100.0 * (1.0 - box_m / inf);
            s += &format!(
                "  periodic images in the {} cm box: {:.1} % of the sideways drag, {:.1} % of the axial, {:.1} % of the spin drag\n",
                first.side,
                share(m.sideways, self.unbounded.sideways),
                share(m.axial, self.unbounded.axial),
                share(m.spin, self.unbounded.spin)
            );
        }
        s += &format!(
            "  blob matching the unbounded sideways drag: ε = {:.5} cm = {:.4} c; there the Stokes rod's axial mobility is {:+.1} % and its spin mobility {:+.1} % of the IB rod's\n",
            self.blob,
            self.blob_per_kernel_width,
            100.0 * (self.stokes.axial / self.unbounded.axial - 1.0),
            100.0 * (self.stokes.spin / self.unbounded.spin - 1.0)
        );
        let sm = self.stokes_spin_matched;
        s += &format!(
            "  blob matching the unbounded spin drag: ε = {:.5} cm = {:.4} c; there the Stokes rod's sideways mobility is {:+.1} % and its axial mobility {:+.1} % of the IB rod's\n",
            self.spin_blob,
            self.spin_blob / self.kernel_width,
            100.0 * (sm.sideways / self.unbounded.sideways - 1.0),
            100.0 * (sm.axial / self.unbounded.axial - 1.0)
        );
        if self.interrupted {
            s += "  interrupted (SIGINT or SIGTERM): only the boxes above were measured, and the fit is of them alone\n";
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inverse_length_fit_recovers_its_law() {
        let s: Vec<(f64, f64)> = [10.0, 15.0, 20.0]
            .iter()
            .map(|l| (*l, 2.0 - 3.0 / l))
            .collect();
        let (inf, c, r) = inverse_length_fit(&s);
        assert!((inf - 2.0).abs() < 1e-12 && (c - 3.0).abs() < 1e-12 && r < 1e-12);
    }

    #[test]
    fn the_matching_blob_gives_the_target_mobility() {
        let o = CalibrateOptions::default();
        let target = stokes_drag(&o, 0.2).sideways;
        let blob = matching_blob(&o, target, 0.15);
        assert!((blob - 0.2).abs() < 1e-9, "{blob}");
    }

    /// The spin-matched blob is bisected on the spin mobility, not the
    /// sideways one: it returns the blob that made a spin mobility, and
    /// that blob's sideways mobility is not the target's.
    #[test]
    fn the_spin_matched_blob_gives_the_target_spin_mobility() {
        let o = CalibrateOptions::default();
        let at = stokes_drag(&o, 0.4);
        let blob = matching_spin_blob(&o, at.spin, 0.15);
        assert!((blob - 0.4).abs() < 1e-9, "{blob}");
        let sideways_blob = matching_blob(&o, at.spin, 0.15);
        assert!((sideways_blob - 0.4).abs() > 1e-3, "{sideways_blob}");
    }
}
