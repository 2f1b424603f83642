//! Periodic incompressible Navier-Stokes, solved exactly in Fourier space
//! (docs/method.md §4 step 3).

pub mod fft3;
pub mod stokes_box;
pub mod symbols;

use crate::grid::{Aligned, Grid, VectorField};
use fft3::{RealFft3, C64};
#[cfg(test)]
use rayon::prelude::*;

/// Fluid constants (docs/method.md §6).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FluidParams {
    /// Density `ρ`, g/cm³.
    pub density: f64,
    /// Dynamic viscosity `μ`, g/(cm s).
    pub viscosity: f64,
    /// Whether the advection term `ρ S_h(u)` is kept (scene key
    /// `fluid.advection`; without it the fluid is the unsteady Stokes
    /// equations, exact in the creeping-flow limit).
    pub advection: bool,
}

impl Default for FluidParams {
    fn default() -> Self {
        FluidParams {
            density: 1.0,
            viscosity: 0.01,
            advection: true,
        }
    }
}

/// Owns the velocity, the right-hand side, the transforms and the symbols.
pub struct FluidSolver {
    grid: Grid,
    params: FluidParams,
    /// Velocity `u` at the current time level.
    u: VectorField,
    /// Right-hand side `ρ/dt u - ρ S_h(u) + f`, built in place each step.
    rhs: VectorField,
    /// `u^n` kept through the two solves of the midpoint scheme, or through
    /// the trapezoidal scheme's solve (allocated by
    /// [`FluidSolver::enable_midpoint`] or
    /// [`FluidSolver::enable_trapezoidal`], empty otherwise).
    start: Option<VectorField>,
    /// The trapezoidal scheme's advection of the previous step (allocated by
    /// [`FluidSolver::enable_trapezoidal`] when the advection term is kept).
    history: Option<AdvectionHistory>,
    spec: [Aligned<C64>; 3],
    fft: RealFft3,
    /// The forms of the vector kernels this solver runs, detected once.
    kernels: VectorKernels,
    /// `sin(2π m / N) / h` per axis index, exactly 0 at `m = 0, N/2`.
    gradient_symbol: Vec<f64>,
    /// `-(4/h²) sin²(π m / N)` per axis index.
    laplacian_symbol: Vec<f64>,
}

impl FluidSolver {
    /// A fluid at rest on `grid`.
    pub fn new(grid: Grid, params: FluidParams) -> Self {
        let n = grid.n;
        let fft = RealFft3::new(n);
        let len = fft.spectrum_len();
        let zero = C64::new(0.0, 0.0);
        let gradient_symbol = symbols::gradient(&grid);
        let laplacian_symbol = symbols::laplacian(&grid);
        FluidSolver {
            grid,
            params,
            u: VectorField::zeros(&grid),
            rhs: VectorField::zeros(&grid),
            start: None,
            history: None,
            spec: [(); 3].map(|_| Aligned::filled(zero, len)),
            fft,
            kernels: VectorKernels::detected(),
            gradient_symbol,
            laplacian_symbol,
        }
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The fluid constants.
    pub fn params(&self) -> &FluidParams {
        &self.params
    }

    /// Velocity at the current time level.
    pub fn velocity(&self) -> &VectorField {
        &self.u
    }

    /// Mutable velocity (initial conditions, tests).
    pub fn velocity_mut(&mut self) -> &mut VectorField {
        &mut self.u
    }

    /// The forms of the vector kernels (the explicit right-hand side and
    /// the Fourier solve) this solver runs, detected on this processor
    /// when it was made.
    pub fn vector_kernels(&self) -> VectorKernels {
        self.kernels
    }

    /// Kinetic energy `½ ρ Σ |u|² h³` (docs/method.md §7).
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.params.density * self.u.sum_squares() * self.grid.cell_volume()
    }

    /// Allocates the copy of `u^n` the midpoint scheme needs (once).
    pub fn enable_midpoint(&mut self) {
        if self.start.is_none() {
            self.start = Some(VectorField::zeros(&self.grid));
        }
    }

    /// Allocates what the trapezoidal scheme needs (once): the copy of
    /// `u^n` and, when the advection term is kept, the previous step's
    /// advection `S_h(u^{n-1})` for the Adams-Bashforth extrapolation.
    pub fn enable_trapezoidal(&mut self) {
        self.enable_midpoint();
        if self.params.advection && self.history.is_none() {
            self.history = Some(AdvectionHistory {
                field: VectorField::zeros(&self.grid),
                dt: None,
            });
        }
    }

    /// The trapezoidal scheme's previous advection `S_h(u^{n-1})` and the
    /// step `dt_{n-1}` it was taken before; `None` before its first step,
    /// without advection, and for the other schemes.
    pub fn advection_history(&self) -> Option<(f64, &VectorField)> {
        let h = self.history.as_ref()?;
        Some((h.dt?, &h.field))
    }

    /// Restores [`FluidSolver::advection_history`] (a resumed run):
    /// `Some((dt, field))` sets it, `None` forgets it (the next trapezoidal
    /// step then starts the extrapolation again). Returns false, changing
    /// nothing, when a field is given that this solver does not keep or
    /// whose size does not match.
    pub fn set_advection_history(&mut self, history: Option<(f64, &[Vec<f64>; 3])>) -> bool {
        match (history, self.history.as_mut()) {
            (None, Some(h)) => {
                h.dt = None;
                true
            }
            (None, None) => true,
            (Some((dt, field)), Some(h)) => {
                if field.iter().any(|c| c.len() != self.grid.cell_count()) {
                    return false;
                }
                for (dst, src) in h.field.comps.iter_mut().zip(field) {
                    dst.copy_from_slice(src);
                }
                h.dt = Some(dt);
                true
            }
            (Some(_), None) => false,
        }
    }

    /// The forward transforms of the right-hand side `explicit + force`
    /// and the Fourier solve, in two passes over the grid: each x plane `i`
    /// of the explicit right-hand side of `which` is built in a cached
    /// scratch plane, `force(i, planes)` adds the spread force to it, and
    /// the plane is transformed along z and y at once; the solve of each
    /// z-wavenumber plane follows its x transforms. The same arithmetic,
    /// in the same order per value, as the separate passes (the explicit
    /// right-hand side over the whole grid, the force added to it, the
    /// three forward transforms, the solve with [`Explicit::solve_dt`]),
    /// which a test holds it to bit for bit; the right-hand side field is
    /// not written. The inverse
    /// transforms follow ([`FluidSolver::transform_velocity`] or, after the
    /// corrector, [`FluidSolver::transform_velocity_and_finish_midpoint`]).
    pub fn transform_explicit_and_solve<F>(&mut self, dt: f64, which: Explicit, force: F)
    where
        F: Fn(usize, [&mut [f64]; 3]) + Sync,
    {
        let (g, kernels) = (self.grid, self.kernels);
        let t = Terms::of(
            &self.grid,
            &self.params,
            &mut self.u,
            &mut self.start,
            &mut self.history,
            dt,
            which,
        );
        let solve = PlaneSolver::new(
            kernels,
            &g,
            &self.params,
            which.solve_dt(dt),
            &self.gradient_symbol,
            &self.laplacian_symbol,
        );
        let [sx, sy, sz] = &mut self.spec;
        self.fft.forward3_then(
            |i, [px, py, pz]| {
                rhs_plane(kernels, &g, &t, i, [&mut *px, &mut *py, &mut *pz]);
                force(i, [px, py, pz]);
            },
            [&t.u.comps[0], &t.u.comps[1], &t.u.comps[2]],
            t.add
                .map(|(_, s)| [&s.comps[0][..], &s.comps[1][..], &s.comps[2][..]]),
            [sx, sy, sz],
            |m, [px, py, pz]| solve.plane(m, px, py, pz),
        );
    }

    /// Inverse transforms with the midpoint scheme's final
    /// `u^{n+1} = 2 v - u^n` fused into the last pass of each, written over
    /// the kept `u^n` (whose values that pass reads), which then becomes
    /// the velocity (the buffers are exchanged); the same arithmetic as
    /// [`FluidSolver::transform_velocity`] then `2 v - u^n` over the whole
    /// field.
    pub fn transform_velocity_and_finish_midpoint(&mut self) {
        let start = self
            .start
            .as_mut()
            .expect("FluidSolver::enable_midpoint before a midpoint step");
        for (spec, s) in self.spec.iter_mut().zip(&mut start.comps) {
            self.fft.inverse_onto(spec, s, |v, s| {
                for (s, v) in s.iter_mut().zip(v) {
                    *s = 2.0 * v - *s;
                }
            });
        }
        std::mem::swap(&mut self.u, start);
    }

    /// Inverse transforms of the solved spectrum into the velocity.
    pub fn transform_velocity(&mut self) {
        for c in 0..3 {
            self.fft.inverse(&mut self.spec[c], &mut self.u.comps[c]);
        }
    }

    /// The transforms, for measuring the FFT floor of a step.
    pub fn transforms_mut(&mut self) -> (&mut RealFft3, &mut VectorField, &mut [Aligned<C64>; 3]) {
        (&mut self.fft, &mut self.rhs, &mut self.spec)
    }
}

/// The step in separate passes over the grid, which the fused passes of
/// [`FluidSolver::transform_explicit_and_solve`] and
/// [`FluidSolver::transform_velocity_and_finish_midpoint`] are held to bit
/// for bit, and a way to set a right-hand side by hand (tests only).
#[cfg(test)]
impl FluidSolver {
    /// Builds the explicit right-hand side of `which` (see [`Explicit`])
    /// into [`FluidSolver::rhs_mut`] in one pass over the grid; the caller
    /// then adds the spread force there and calls
    /// [`FluidSolver::finish_step`] with [`Explicit::solve_dt`]. The
    /// separate passes that [`FluidSolver::transform_explicit_and_solve`]
    /// fuses (and must match bit for bit).
    pub(crate) fn begin(&mut self, dt: f64, which: Explicit) {
        let g = self.grid;
        let t = Terms::of(
            &self.grid,
            &self.params,
            &mut self.u,
            &mut self.start,
            &mut self.history,
            dt,
            which,
        );
        explicit_rhs(&g, &t, &mut self.rhs);
    }

    /// `u^{n+1} = 2 v - u^n` after the corrector's solve.
    pub(crate) fn finish_midpoint(&mut self) {
        let start = self
            .start
            .as_ref()
            .expect("FluidSolver::enable_midpoint before a midpoint step");
        for (u, s) in self.u.comps.iter_mut().zip(&start.comps) {
            u.par_iter_mut()
                .zip(s.par_iter())
                .for_each(|(u, s)| *u = 2.0 * *u - s);
        }
    }

    /// The right-hand side being assembled this step.
    pub(crate) fn rhs_mut(&mut self) -> &mut VectorField {
        &mut self.rhs
    }

    /// Solves `(ρ/dt - μ L_h) û = P r̂` and stores `u^{n+1}` (docs/method.md §4
    /// step 3). Consumes the right-hand side built by [`FluidSolver::begin`].
    pub(crate) fn finish_step(&mut self, dt: f64) {
        self.transform_rhs();
        self.solve_spectral(dt);
        self.transform_velocity();
    }

    /// Forward transforms of the three right-hand-side components (the
    /// right-hand side is consumed).
    pub(crate) fn transform_rhs(&mut self) {
        for c in 0..3 {
            self.fft.forward(&mut self.rhs.comps[c], &mut self.spec[c]);
        }
    }

    /// The pointwise Fourier solve: `û = P r̂ / (ρ/dt - μ L̂_h)`, normalized
    /// by `1/N³` for the inverse transform. Where `|ĝ| = 0` no projection is
    /// applied (docs/method.md §4 step 3).
    pub(crate) fn solve_spectral(&mut self, dt: f64) {
        let n = self.grid.n;
        let solve = PlaneSolver::new(
            self.kernels,
            &self.grid,
            &self.params,
            dt,
            &self.gradient_symbol,
            &self.laplacian_symbol,
        );
        let ps = self.fft.spectrum_plane();
        let [sx, sy, sz] = &mut self.spec;
        sx.par_chunks_mut(ps)
            .zip(sy.par_chunks_mut(ps))
            .zip(sz.par_chunks_mut(ps))
            .enumerate()
            .for_each(|(m, ((px, py), pz))| {
                let nn = n * n;
                solve.plane(m, &mut px[..nn], &mut py[..nn], &mut pz[..nn])
            });
    }
}

/// The explicit right-hand side of a fluid solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Explicit {
    /// Backward Euler over `dt`: `ρ/dt u - ρ S_h(u)` with the skew-symmetric
    /// advection `S_h(u) = ½ (u·D0) u + ½ D0·(u u)` (`ρ/dt u` without
    /// advection), solved with `dt`.
    Euler,
    /// Midpoint scheme, preliminary half step (Peskin 2002 §7):
    /// `ρ/(dt/2) u^n - ρ S_h(u^n)`, solved with `dt/2` (backward Euler over
    /// the half step), which leaves `u^{n+1/2}` in the velocity. `u^n` is
    /// kept aside for the corrector by exchanging the velocity buffer with
    /// the kept one (no copy); the velocity's contents are then undefined
    /// until the inverse transforms.
    Predictor,
    /// Midpoint scheme, final step: with `u^{n+1/2}` in the velocity,
    /// `ρ/(dt/2) u^n - ρ S_h(u^{n+1/2})`. Crank-Nicolson,
    /// `ρ (u^{n+1} - u^n)/dt + ρ S = μ L (u^{n+1} + u^n)/2 + f - D0 p`, is a
    /// backward-Euler half step for `v = (u^{n+1} + u^n)/2`: solved with
    /// `dt/2` as the predictor, then `u^{n+1} = 2 v - u^n`
    /// ([`FluidSolver::transform_velocity_and_finish_midpoint`]).
    Corrector,
    /// Trapezoidal scheme, its one solve: Crank-Nicolson viscosity and the
    /// advection extrapolated to `t^{n+1/2}` by Adams-Bashforth,
    /// `ρ (u^{n+1} - u^n)/dt + ρ N^{n+1/2} = μ L (u^{n+1} + u^n)/2 + f - D0 p`
    /// with `N^{n+1/2} = (1 + r/2) S_h(u^n) - (r/2) S_h(u^{n-1})`,
    /// `r = dt / dt_{n-1}` (`3/2, -1/2` at a constant step), and
    /// `N^{1/2} = S_h(u^0)` on the first step. As the corrector, a
    /// backward-Euler half step for `v = (u^{n+1} + u^n)/2`: the right-hand
    /// side `ρ/(dt/2) u^n - ρ N^{n+1/2}`, solved with `dt/2`, then
    /// `u^{n+1} = 2 v - u^n`
    /// ([`FluidSolver::transform_velocity_and_finish_midpoint`]). `u^n` is
    /// kept aside as by the predictor; `S_h(u^n)` replaces `S_h(u^{n-1})`
    /// in the history, plane by plane, as the right-hand side is built.
    Trapezoidal,
}

impl Explicit {
    /// The step the solve of `which` uses within a time step `dt`.
    pub fn solve_dt(self, dt: f64) -> f64 {
        match self {
            Explicit::Euler => dt,
            Explicit::Predictor | Explicit::Corrector | Explicit::Trapezoidal => 0.5 * dt,
        }
    }

    /// True when the solve's velocity is `v = (u^{n+1} + u^n)/2`, to be
    /// finished by `u^{n+1} = 2 v - u^n`.
    pub fn finishes_midpoint(self) -> bool {
        matches!(self, Explicit::Corrector | Explicit::Trapezoidal)
    }
}

/// The trapezoidal scheme's advection `S_h(u^{n-1})` of the previous step.
struct AdvectionHistory {
    field: VectorField,
    /// The step `dt_{n-1}` that followed `u^{n-1}`; `None` before the first
    /// step (the field is then not read).
    dt: Option<f64>,
}

/// The x planes of a field, written by parallel tasks, each plane by one.
#[derive(Clone, Copy)]
struct PlanesMut<'a> {
    comps: [*mut f64; 3],
    plane: usize,
    planes: usize,
    _field: std::marker::PhantomData<&'a mut VectorField>,
}

// SAFETY: the pointers are only used through `PlanesMut::plane`, whose
// callers take each plane at most once per pass (see there).
unsafe impl Send for PlanesMut<'_> {}
unsafe impl Sync for PlanesMut<'_> {}

impl<'a> PlanesMut<'a> {
    fn of(field: &'a mut VectorField, n: usize) -> Self {
        let [x, y, z] = &mut field.comps;
        debug_assert!(x.len() == n * n * n && y.len() == x.len() && z.len() == x.len());
        PlanesMut {
            comps: [x.as_mut_ptr(), y.as_mut_ptr(), z.as_mut_ptr()],
            plane: n * n,
            planes: n,
            _field: std::marker::PhantomData,
        }
    }

    /// The three components' x plane `i`.
    ///
    /// # Safety
    /// No two live borrows of the same plane may exist: each pass over the
    /// grid takes every plane once (the first pass of
    /// [`RealFft3::forward3_then`], and the tests' pass over the whole
    /// grid, call the right-hand side of each plane exactly once).
    unsafe fn plane(self, i: usize) -> [&'a mut [f64]; 3] {
        assert!(i < self.planes);
        let (start, len) = (i * self.plane, self.plane);
        // SAFETY: in bounds (checked above); unaliased by the caller's contract.
        self.comps
            .map(|p| unsafe { std::slice::from_raw_parts_mut(p.add(start), len) })
    }
}

/// The terms of an explicit right-hand side `a u - b S_h(u) (+ c s)`
/// ([`rhs_plane`]): `b` is `None` without advection (`a u` alone),
/// `add = Some((c, s))` adds `c s`. `keep = Some((e, h))` (with `b`, never
/// with `add`): `a u - b S_h(u) + e h` instead (`a u - b S_h(u)` when `e`
/// is `None`), and `S_h(u)` is stored into `h`, each plane after its old
/// value is read.
struct Terms<'a> {
    a: f64,
    b: Option<f64>,
    u: &'a VectorField,
    add: Option<(f64, &'a VectorField)>,
    keep: Option<(Option<f64>, PlanesMut<'a>)>,
}

impl<'a> Terms<'a> {
    /// The terms of `which` with time step `dt`; for the predictor and the
    /// trapezoidal step, first exchanges the velocity `u` with the kept copy
    /// of `u^n`; for the trapezoidal step, takes the Adams-Bashforth
    /// weights from the history's step and records `dt` there.
    fn of(
        grid: &Grid,
        params: &FluidParams,
        u: &'a mut VectorField,
        start: &'a mut Option<VectorField>,
        history: &'a mut Option<AdvectionHistory>,
        dt: f64,
        which: Explicit,
    ) -> Self {
        let rho = params.density;
        // ρ S_h(u) when the advection term is kept.
        let b = params.advection.then_some(rho);
        const KEPT: &str = "FluidSolver::enable_midpoint before a midpoint step";
        match which {
            Explicit::Euler => Terms {
                b,
                a: rho / dt,
                u,
                add: None,
                keep: None,
            },
            Explicit::Predictor => {
                let start = start.as_mut().expect(KEPT);
                std::mem::swap(u, start);
                Terms {
                    b,
                    a: 2.0 * rho / dt,
                    u: start,
                    add: None,
                    keep: None,
                }
            }
            Explicit::Corrector => Terms {
                b,
                a: 0.0,
                u,
                add: Some((2.0 * rho / dt, start.as_ref().expect(KEPT))),
                keep: None,
            },
            Explicit::Trapezoidal => {
                let start = start
                    .as_mut()
                    .expect("FluidSolver::enable_trapezoidal before a trapezoidal step");
                std::mem::swap(u, start);
                let (b, keep) = match (b, history.as_mut()) {
                    (Some(_), Some(h)) => {
                        let weights = h.dt.map(|previous| 0.5 * (dt / previous));
                        h.dt = Some(dt);
                        let planes = PlanesMut::of(&mut h.field, grid.n);
                        match weights {
                            // N = (1 + r/2) S(u^n) - (r/2) S(u^{n-1}).
                            Some(half_r) => (
                                Some(rho * (1.0 + half_r)),
                                Some((Some(rho * half_r), planes)),
                            ),
                            None => (Some(rho), Some((None, planes))),
                        }
                    }
                    (Some(_), None) => panic!(
                        "FluidSolver::enable_trapezoidal before a trapezoidal step with advection"
                    ),
                    (None, _) => (None, None),
                };
                Terms {
                    b,
                    a: 2.0 * rho / dt,
                    u: start,
                    add: None,
                    keep,
                }
            }
        }
    }
}

/// The instruction set the grid's vector kernels (the explicit right-hand
/// side and the Fourier solve) are compiled for and run with on this
/// processor, chosen at run time. Every form does the same operations on
/// each value, without fused multiply-adds: the same bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VectorKernels {
    /// Eight lanes and 32 vector registers (x86-64 with AVX-512F).
    Avx512f,
    /// Four lanes (x86-64 with AVX2).
    Avx2,
    /// The build's own target (two lanes on x86-64).
    Portable,
}

impl VectorKernels {
    /// The widest form this processor runs.
    #[inline]
    pub fn detected() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return VectorKernels::Avx512f;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return VectorKernels::Avx2;
            }
        }
        VectorKernels::Portable
    }
}

/// The constants of the pointwise Fourier solve of one step.
struct PlaneSolver<'a> {
    kernels: VectorKernels,
    n: usize,
    scale: f64,
    rho_dt: f64,
    mu: f64,
    gradient: &'a [f64],
    laplacian: &'a [f64],
}

impl<'a> PlaneSolver<'a> {
    fn new(
        kernels: VectorKernels,
        grid: &Grid,
        params: &FluidParams,
        dt: f64,
        gradient: &'a [f64],
        laplacian: &'a [f64],
    ) -> Self {
        let n = grid.n;
        PlaneSolver {
            kernels,
            n,
            scale: 1.0 / (n * n * n) as f64,
            rho_dt: params.density / dt,
            mu: params.viscosity,
            gradient,
            laplacian,
        }
    }

    /// `û = P r̂ / (ρ/dt - μ L̂_h) / N³` on z-wavenumber plane `m` of the
    /// three components, compiled for AVX-512F or AVX2 where the processor
    /// has it (eight or four divisions at once, the same bits).
    fn plane(&self, m: usize, px: &mut [C64], py: &mut [C64], pz: &mut [C64]) {
        match self.kernels {
            // SAFETY: `kernels` is `VectorKernels::detected()` (the fluid solver's): AVX-512F.
            #[cfg(target_arch = "x86_64")]
            VectorKernels::Avx512f => unsafe { self.plane_avx512(m, px, py, pz) },
            // SAFETY: `kernels` is `VectorKernels::detected()` (the fluid solver's): AVX2.
            #[cfg(target_arch = "x86_64")]
            VectorKernels::Avx2 => unsafe { self.plane_avx2(m, px, py, pz) },
            _ => self.plane_body(m, px, py, pz),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn plane_avx512(&self, m: usize, px: &mut [C64], py: &mut [C64], pz: &mut [C64]) {
        self.plane_body(m, px, py, pz);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn plane_avx2(&self, m: usize, px: &mut [C64], py: &mut [C64], pz: &mut [C64]) {
        self.plane_body(m, px, py, pz);
    }

    /// The solve of [`PlaneSolver::plane`] without a branch in the loop, so
    /// that it vectorizes (four divisions at once): where `|ĝ|² = 0` the
    /// projection is computed with `|ĝ|² = 1` and discarded by a select.
    /// Each kept value gets the operations of the plain form, in its order
    /// (`(a - (a·ĝ/|ĝ|²) ĝ) d` with `d = (1/N³)/(ρ/dt - μ L̂_h)`, or `a d`),
    /// so the bits are the same.
    #[inline(always)]
    fn plane_body(&self, m: usize, px: &mut [C64], py: &mut [C64], pz: &mut [C64]) {
        let n = self.n;
        let (gs, ls) = (&self.gradient[..n], &self.laplacian[..n]);
        let (scale, rho_dt, mu) = (self.scale, self.rho_dt, self.mu);
        let (gz, lz) = (gs[m], ls[m]);
        for j in 0..n {
            let (gy, ly) = (gs[j], ls[j]);
            let row = j * n..(j + 1) * n;
            let (rx, ry, rz) = (&mut px[row.clone()], &mut py[row.clone()], &mut pz[row]);
            for i in 0..n {
                let (gx, lx) = (gs[i], ls[i]);
                let denom = scale / (rho_dt - mu * (lx + ly + lz));
                let g2 = gx * gx + gy * gy + gz * gz;
                let project = g2 > 0.0;
                let g2 = if project { g2 } else { 1.0 };
                let (a, b, c) = (rx[i], ry[i], rz[i]);
                let dot_re = (a.re * gx + b.re * gy + c.re * gz) / g2;
                let dot_im = (a.im * gx + b.im * gy + c.im * gz) / g2;
                let solved = |v: C64, g: f64| {
                    let projected =
                        C64::new((v.re - dot_re * g) * denom, (v.im - dot_im * g) * denom);
                    let plain = C64::new(v.re * denom, v.im * denom);
                    if project {
                        projected
                    } else {
                        plain
                    }
                };
                rx[i] = solved(a, gx);
                ry[i] = solved(b, gy);
                rz[i] = solved(c, gz);
            }
        }
    }
}

/// `out = a u - b S_h(u)` with `S_h` the skew-symmetric centred advection
/// `S_h(u)_c = ½ Σ_d [u_d D0_d u_c + D0_d (u_d u_c)]` (docs/method.md §4 step 3).
#[cfg(test)]
fn advection_rhs(g: &Grid, u: &VectorField, a: f64, b: f64, out: &mut VectorField) {
    let t = Terms {
        a,
        b: Some(b),
        u,
        add: None,
        keep: None,
    };
    explicit_rhs(g, &t, out);
}

/// `rhs = a u - b S_h(u) (+ c s)` of terms `t`, in one pass over the grid
/// (parallel over x planes), the same arithmetic per cell as the fused pass
/// of [`FluidSolver::transform_explicit_and_solve`].
#[cfg(test)]
fn explicit_rhs(g: &Grid, t: &Terms, rhs: &mut VectorField) {
    let n = g.n;
    let [ox, oy, oz] = &mut rhs.comps;
    ox.par_chunks_mut(n * n)
        .zip(oy.par_chunks_mut(n * n))
        .zip(oz.par_chunks_mut(n * n))
        .enumerate()
        .for_each(|(i, ((px, py), pz))| {
            rhs_plane(VectorKernels::detected(), g, t, i, [px, py, pz])
        });
}

/// The right-hand side of x plane `i` of terms `t` (see [`Terms`]), into
/// the three components' planes `out`, in the form `kernels` (always
/// [`VectorKernels::detected`]: AVX-512F or AVX2 where the processor has
/// it, eight or four lanes instead of SSE2's two; the same operations on
/// each value, without fused multiply-adds, so the same bits).
fn rhs_plane(kernels: VectorKernels, g: &Grid, t: &Terms, i: usize, out: [&mut [f64]; 3]) {
    match kernels {
        // SAFETY: `kernels` is `VectorKernels::detected()` (the solver's, or a test's): AVX-512F.
        #[cfg(target_arch = "x86_64")]
        VectorKernels::Avx512f => unsafe { rhs_plane_avx512(g, t, i, out) },
        // SAFETY: `kernels` is `VectorKernels::detected()` (the solver's, or a test's): AVX2.
        #[cfg(target_arch = "x86_64")]
        VectorKernels::Avx2 => unsafe { rhs_plane_avx2(g, t, i, out) },
        _ => rhs_plane_body(g, t, i, out),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn rhs_plane_avx2(g: &Grid, t: &Terms, i: usize, out: [&mut [f64]; 3]) {
    rhs_plane_body(g, t, i, out);
}

/// [`rhs_plane`] in eight lanes and 32 vector registers (AVX-512F), the
/// same operations on each value.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn rhs_plane_avx512(g: &Grid, t: &Terms, i: usize, out: [&mut [f64]; 3]) {
    rhs_plane_body(g, t, i, out);
}

/// [`rhs_plane`]: `a u - b S_h(u)` (and `+ c s0` with an added field) in
/// one pass over the plane, each value finished as its `S` is made
/// ([`advection_plane`]); with a kept field, in two: `S` into `out`, then
/// the terms of each cell from `u`, that `S` and the field, one component
/// at a time. `S` is stored and read back unchanged, so each value gets the
/// same operations either way, in their order.
#[inline(always)]
fn rhs_plane_body(g: &Grid, t: &Terms, i: usize, [px, py, pz]: [&mut [f64]; 3]) {
    let Terms { a, b, u, add, keep } = *t;
    let n = g.n;
    let nn = n * n;
    let pc = i * nn;
    let Some(b) = b else {
        // a u (+ c s): no stencil.
        for (q, o) in [px, py, pz].into_iter().enumerate() {
            let v = &u.comps[q][pc..pc + nn];
            match add {
                None => o.iter_mut().zip(v).for_each(|(o, v)| *o = a * v),
                Some((c, s)) => {
                    let s = &s.comps[q][pc..pc + nn];
                    for ((o, v), s) in o.iter_mut().zip(v).zip(s) {
                        *o = a * v + c * s;
                    }
                }
            }
        }
        return;
    };
    debug_assert!(keep.is_none() || add.is_none(), "keep excludes add");
    let mut out = [px, py, pz];
    let k = 0.25 / g.h;
    fn plane(f: &VectorField, q: usize, pc: usize, nn: usize) -> &[f64] {
        &f.comps[q][pc..pc + nn]
    }
    let Some((e, planes)) = keep else {
        // Each value finished as its S is made: a u - b S, or
        // (a u - b S) + c s0.
        match add {
            None => advection_plane(u, n, i, k, &mut out, |_, _, v, s| a * v - b * s),
            Some((c, s0)) => {
                let s0 = [0, 1, 2].map(|q| plane(s0, q, pc, nn));
                let finish = |q: usize, x: usize, v: f64, s: f64| (a * v - b * s) + c * s0[q][x];
                advection_plane(u, n, i, k, &mut out, finish);
            }
        }
        return;
    };
    // S into `out`, then the terms of each cell from `u`, that `S` and the
    // kept field; `S` is stored and read back unchanged, so each value gets
    // the operations of one pass, in their order.
    advection_plane(u, n, i, k, &mut out, |_, _, _, s| s);
    // SAFETY: every pass calls this once per plane `i` (see `PlanesMut::plane`).
    let h = unsafe { planes.plane(i) };
    for (q, (o, h)) in out.into_iter().zip(h).enumerate() {
        let v = plane(u, q, pc, nn);
        match e {
            // a u - b S + e h, then h = S.
            Some(e) => {
                for ((o, h), v) in o.iter_mut().zip(h.iter_mut()).zip(v) {
                    let s = *o;
                    *o = (a * v - b * s) + e * *h;
                    *h = s;
                }
            }
            None => {
                for ((o, h), v) in o.iter_mut().zip(h.iter_mut()).zip(v) {
                    let s = *o;
                    *o = a * v - b * s;
                    *h = s;
                }
            }
        }
    }
}

/// The advection `S_h(u)` of x plane `i`, each value `s` stored in `out`
/// as `finish(q, x, u, s)` with its component `q`, its cell's index `x` in
/// the plane and the cell's velocity component `u` (the identity, or the
/// terms of the right-hand side), its stencil read in place. The
/// rows `1..n - 1` run as one straight loop over their cells
/// (their y neighbours the plane shifted by `±n`, their z neighbours
/// shifted by `±1`, which is wrong at the two ends of each row); then the
/// rows 0 and `n - 1`, whose y neighbours wrap, row by row; then the end
/// cells of the rows between, with their z neighbours wrapped, overwrite
/// the values the straight loop left there. Each value is a function of
/// `u` alone, so the order leaves the bits as they are. The common grid
/// sizes get their own copy of the loops (`N = n`), in which every
/// neighbour is a fixed distance from its cell: nine planes' starts and
/// one index then address the whole stencil.
#[inline(always)]
fn advection_plane<F>(
    u: &VectorField,
    n: usize,
    i: usize,
    k: f64,
    out: &mut [&mut [f64]; 3],
    finish: F,
) where
    F: Fn(usize, usize, f64, f64) -> f64 + Copy,
{
    match n {
        16 => advection_plane_n::<16, F>(u, n, i, k, out, finish),
        32 => advection_plane_n::<32, F>(u, n, i, k, out, finish),
        64 => advection_plane_n::<64, F>(u, n, i, k, out, finish),
        128 => advection_plane_n::<128, F>(u, n, i, k, out, finish),
        256 => advection_plane_n::<256, F>(u, n, i, k, out, finish),
        _ => advection_plane_n::<0, F>(u, n, i, k, out, finish),
    }
}

/// [`advection_plane`] for `n = N`, or any `n` with `N = 0`.
#[inline(always)]
fn advection_plane_n<const N: usize, F>(
    u: &VectorField,
    n: usize,
    i: usize,
    k: f64,
    out: &mut [&mut [f64]; 3],
    finish: F,
) where
    F: Fn(usize, usize, f64, f64) -> f64 + Copy,
{
    debug_assert!(N == 0 || N == n);
    let n = if N > 0 { N } else { n };
    let nn = n * n;
    let (pc, pp, pm) = (i * nn, ((i + 1) % n) * nn, ((i + n - 1) % n) * nn);
    let plane = |base: usize| -> [&[f64]; 3] {
        [
            &u.comps[0][base..base + nn],
            &u.comps[1][base..base + nn],
            &u.comps[2][base..base + nn],
        ]
    };
    let planes = Planes::of(plane(pc), plane(pp), plane(pm));
    if n > 2 {
        let (lo, len) = (n, (n - 2) * n);
        let s = planes.stencil(len, [lo, lo + 1, lo - 1, lo + n, lo - n]);
        let [ox, oy, oz] = out;
        let (ox, oy, oz) = (
            &mut ox[lo..lo + len],
            &mut oy[lo..lo + len],
            &mut oz[lo..lo + len],
        );
        for l in 0..len {
            // SAFETY: `l < len`, the stencil's length.
            let (v, sv) = unsafe { advection_at(&s, l, k) };
            ox[l] = finish(0, lo + l, v[0], sv[0]);
            oy[l] = finish(1, lo + l, v[1], sv[1]);
            oz[l] = finish(2, lo + l, v[2], sv[2]);
        }
    }
    for j in [0, n - 1] {
        let mut o = out.each_mut().map(|o| &mut o[j * n..(j + 1) * n]);
        let (row, yp, ym) = (j * n, (j + 1) % n * n, (j + n - 1) % n * n);
        let m = n - 2;
        let s = planes.stencil(m, [row + 1, row + 2, row, yp + 1, ym + 1]);
        for l in 0..m {
            // SAFETY: `l < m`, the stencil's length.
            let (v, sv) = unsafe { advection_at(&s, l, k) };
            for q in 0..3 {
                o[q][l + 1] = finish(q, row + 1 + l, v[q], sv[q]);
            }
        }
        row_ends(&planes, j, k, n, &mut o, finish);
    }
    for j in 1..n - 1 {
        let mut o = out.each_mut().map(|o| &mut o[j * n..(j + 1) * n]);
        row_ends(&planes, j, k, n, &mut o, finish);
    }
}

/// `S_h(u)` at the two end cells of row `j`, whose z neighbours wrap: cell 0
/// (its z neighbours 1 and `n - 1`) and cell `n - 1` (0 and `n - 2`).
#[inline(always)]
fn row_ends<F>(p: &Planes, j: usize, k: f64, n: usize, o: &mut [&mut [f64]; 3], finish: F)
where
    F: Fn(usize, usize, f64, f64) -> f64,
{
    let (row, yp, ym) = (j * n, (j + 1) % n * n, (j + n - 1) % n * n);
    for (l, lp, lm) in [(0, 1, n - 1), (n - 1, 0, n - 2)] {
        let s = p.stencil(1, [row + l, row + lp, row + lm, yp + l, ym + l]);
        // SAFETY: the stencil's length is 1.
        let (v, sv) = unsafe { advection_at(&s, 0, k) };
        for q in 0..3 {
            o[q][l] = finish(q, row + l, v[q], sv[q]);
        }
    }
}

/// x plane `i` of the three velocity components (`c`) and the planes
/// `i ± 1` beside it (`xp`, `xm`), read in place; all nine of one length.
struct Planes<'a> {
    c: [&'a [f64]; 3],
    xp: [&'a [f64]; 3],
    xm: [&'a [f64]; 3],
    len: usize,
}

impl<'a> Planes<'a> {
    #[inline(always)]
    fn of(c: [&'a [f64]; 3], xp: [&'a [f64]; 3], xm: [&'a [f64]; 3]) -> Self {
        let len = c[0].len();
        assert!([c, xp, xm].iter().flatten().all(|p| p.len() == len));
        Planes { c, xp, xm, len }
    }

    /// The stencil of a run of `len` cells whose first cell, z neighbours
    /// and y neighbours are at `[at, zp, zm, yp, ym]` in plane `c` (its x
    /// neighbours at `at` in `xp` and `xm`).
    #[inline(always)]
    fn stencil(&self, len: usize, [at, zp, zm, yp, ym]: [usize; 5]) -> Stencil<'a> {
        assert!([at, zp, zm, yp, ym].iter().all(|o| o + len <= self.len));
        Stencil {
            c: self.c,
            xp: self.xp,
            xm: self.xm,
            len,
            at,
            zp,
            zm,
            yp,
            ym,
        }
    }
}

/// The cells of a run of the three components and their neighbours, read
/// in place: cell `l` of the run is `c[q][at + l]`, its z neighbours
/// `c[q][zp + l]` and `c[q][zm + l]`, its y neighbours `c[q][yp + l]` and
/// `c[q][ym + l]`, its x neighbours `xp[q][at + l]` and `xm[q][at + l]`.
/// Made by [`Planes::stencil`] only, which checks that every cell of the
/// run and its neighbours lies within the planes.
struct Stencil<'a> {
    c: [&'a [f64]; 3],
    xp: [&'a [f64]; 3],
    xm: [&'a [f64]; 3],
    len: usize,
    at: usize,
    zp: usize,
    zm: usize,
    yp: usize,
    ym: usize,
}

/// The velocity `u` and the advection `S_h(u)` at cell `l` of the run:
/// `S_c = ¼/h Σ_d [u_d (u_c⁺ - u_c⁻) + (u_d⁺ u_c⁺ - u_d⁻ u_c⁻)]`, the
/// neighbours `±` along `d`. The one place the stencil is written.
///
/// # Safety
/// `l` is below the run's length `s.len`.
#[inline(always)]
unsafe fn advection_at(s: &Stencil, l: usize, k: f64) -> ([f64; 3], [f64; 3]) {
    debug_assert!(l < s.len);
    // SAFETY: `Planes::stencil` checked that `offset + len` is within each
    // plane for every offset, and `l < len`.
    let get = |p: &[f64], o: usize| unsafe { *p.get_unchecked(o + l) };
    let v = [0, 1, 2].map(|q| get(s.c[q], s.at));
    let (axp, axm) = (get(s.xp[0], s.at), get(s.xm[0], s.at));
    let (ayp, aym) = (get(s.c[1], s.yp), get(s.c[1], s.ym));
    let (azp, azm) = (get(s.c[2], s.zp), get(s.c[2], s.zm));
    let mut out = [0.0; 3];
    for (q, out) in out.iter_mut().enumerate() {
        let (fxp, fxm) = (get(s.xp[q], s.at), get(s.xm[q], s.at));
        let (fyp, fym) = (get(s.c[q], s.yp), get(s.c[q], s.ym));
        let (fzp, fzm) = (get(s.c[q], s.zp), get(s.c[q], s.zm));
        let adv = v[0] * (fxp - fxm) + v[1] * (fyp - fym) + v[2] * (fzp - fzm);
        let div = (axp * fxp - axm * fxm) + (ayp * fyp - aym * fym) + (azp * fzp - azm * fzm);
        *out = k * (adv + div);
    }
    (v, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    use crate::testing::lcg;

    fn random_field(g: &Grid, seed: &mut u64) -> VectorField {
        let mut u = VectorField::zeros(g);
        for c in &mut u.comps {
            c.iter_mut().for_each(|v| *v = lcg(seed) - 0.5);
        }
        u
    }

    fn max_divergence(g: &Grid, u: &VectorField) -> f64 {
        let n = g.n as i64;
        let mut worst: f64 = 0.0;
        let at =
            |c: usize, i: i64, j: i64, l: i64| u.comps[c][g.index(g.wrap(i), g.wrap(j), g.wrap(l))];
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    let d = (at(0, i + 1, j, l) - at(0, i - 1, j, l) + at(1, i, j + 1, l)
                        - at(1, i, j - 1, l)
                        + at(2, i, j, l + 1)
                        - at(2, i, j, l - 1))
                        / (2.0 * g.h);
                    worst = worst.max(d.abs());
                }
            }
        }
        worst
    }

    #[test]
    fn projection_leaves_discrete_divergence_at_round_off() {
        let g = Grid::new(16, 10.0);
        let mut seed = 3;
        let mut fluid = fluid16_with(1.0, 0.1, true);
        *fluid.rhs_mut() = random_field(&g, &mut seed);
        fluid.finish_step(0.01);
        let div = max_divergence(&g, fluid.velocity());
        let size = fluid.velocity().max_norm() / g.h;
        assert!(div < 1e-12 * size.max(1.0), "max |D0·u| = {div}");
    }

    /// A solver on the 16³ grid of side 10 cm that the tests share.
    fn fluid16(density: f64, viscosity: f64) -> FluidSolver {
        fluid16_with(density, viscosity, true)
    }

    fn fluid16_with(density: f64, viscosity: f64, advection: bool) -> FluidSolver {
        FluidSolver::new(
            Grid::new(16, 10.0),
            FluidParams {
                density,
                viscosity,
                advection,
            },
        )
    }

    /// Sets `u = (sin(k_y y) cos(k_z z), 0, 0)` (modes 2 and 3), which is
    /// divergence-free and a steady solution of advection, and returns its
    /// 7-point Laplacian eigenvalue.
    fn shear_mode(fluid: &mut FluidSolver) -> f64 {
        let g = fluid.grid;
        let n = g.n;
        let (m1, m2) = (2usize, 3usize);
        let (ky, kz) = (2.0 * PI * m1 as f64 / g.side, 2.0 * PI * m2 as f64 / g.side);
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    let (y, z) = (j as f64 * g.h, l as f64 * g.h);
                    fluid.u.comps[0][g.index(i, j, l)] = (ky * y).sin() * (kz * z).cos();
                }
            }
        }
        let sym = |m: usize| -4.0 / (g.h * g.h) * (PI * m as f64 / n as f64).sin().powi(2);
        sym(m1) + sym(m2)
    }

    #[test]
    fn a_fourier_mode_decays_by_the_backward_euler_factor() {
        let (rho, mu, dt) = (1.0, 0.5, 0.05);
        let mut fluid = fluid16(rho, mu);
        let lh = shear_mode(&mut fluid);
        let factor = (rho / dt) / (rho / dt - mu * lh);
        let before = fluid.u.clone();
        for _ in 0..5 {
            fluid.begin(dt, Explicit::Euler);
            fluid.finish_step(dt);
        }
        let expect = factor.powi(5);
        for (a, b) in fluid.u.comps[0].iter().zip(&before.comps[0]) {
            assert!((a - expect * b).abs() < 1e-13, "{a} vs {}", expect * b);
        }
        assert!(fluid.u.comps[1].iter().all(|v| v.abs() < 1e-14));
    }

    #[test]
    fn the_midpoint_fluid_step_decays_a_fourier_mode_by_the_crank_nicolson_factor() {
        let (rho, mu, dt) = (1.0, 0.5, 0.05);
        let mut fluid = fluid16(rho, mu);
        fluid.enable_midpoint();
        let lh = shear_mode(&mut fluid);
        let a = 0.5 * dt * mu / rho * -lh;
        let factor = (1.0 - a) / (1.0 + a);
        let before = fluid.u.clone();
        for _ in 0..5 {
            fluid.begin(dt, Explicit::Predictor);
            fluid.finish_step(0.5 * dt);
            fluid.begin(dt, Explicit::Corrector);
            fluid.finish_step(0.5 * dt);
            fluid.finish_midpoint();
        }
        let expect = factor.powi(5);
        for (a, b) in fluid.u.comps[0].iter().zip(&before.comps[0]) {
            assert!((a - expect * b).abs() < 1e-13, "{a} vs {}", expect * b);
        }
        assert!(fluid.u.comps[1].iter().all(|v| v.abs() < 1e-14));
    }

    #[test]
    fn the_trapezoidal_fluid_step_decays_a_fourier_mode_by_the_crank_nicolson_factor() {
        // The shear mode is a steady solution of the advection term
        // (S_h(u) = 0 exactly), so the extrapolated advection leaves the
        // factor of the viscous term alone: (1 - a)/(1 + a) per step.
        let (rho, mu, dt) = (1.0, 0.5, 0.05);
        for advection in [true, false] {
            let mut fluid = fluid16_with(rho, mu, advection);
            fluid.enable_trapezoidal();
            let lh = shear_mode(&mut fluid);
            let a = 0.5 * dt * mu / rho * -lh;
            let factor = (1.0 - a) / (1.0 + a);
            let before = fluid.u.clone();
            for _ in 0..5 {
                fluid.begin(dt, Explicit::Trapezoidal);
                fluid.finish_step(0.5 * dt);
                fluid.finish_midpoint();
            }
            let expect = factor.powi(5);
            for (a, b) in fluid.u.comps[0].iter().zip(&before.comps[0]) {
                assert!((a - expect * b).abs() < 1e-13, "{a} vs {}", expect * b);
            }
            assert!(fluid.u.comps[1].iter().all(|v| v.abs() < 1e-14));
        }
    }

    /// `S_h(u)` alone, from [`advection_rhs`].
    fn advection_of(g: &Grid, u: &VectorField) -> VectorField {
        let mut s = VectorField::zeros(g);
        advection_rhs(g, u, 0.0, -1.0, &mut s);
        s
    }

    #[test]
    fn the_trapezoidal_right_hand_side_extrapolates_the_advection_by_adams_bashforth() {
        let (rho, dt0) = (1.3, 0.02);
        let g = Grid::new(16, 10.0);
        let mut seed = 17;
        let u0 = random_field(&g, &mut seed);
        let u1 = random_field(&g, &mut seed);
        let u2 = random_field(&g, &mut seed);
        let mut fluid = fluid16_with(rho, 0.1, true);
        fluid.enable_trapezoidal();
        let max_diff = |a: &VectorField, b: &VectorField| {
            a.comps
                .iter()
                .flatten()
                .zip(b.comps.iter().flatten())
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
        };
        // The first step: N^{1/2} = S(u^0).
        fluid.u = u0.clone();
        fluid.begin(dt0, Explicit::Trapezoidal);
        let s0 = advection_of(&g, &u0);
        let mut expect = VectorField::zeros(&g);
        for ((e, u), s) in expect.comps.iter_mut().zip(&u0.comps).zip(&s0.comps) {
            for ((e, u), s) in e.iter_mut().zip(u).zip(s) {
                *e = 2.0 * rho / dt0 * u - rho * s;
            }
        }
        let scale = expect.max_norm();
        assert!(max_diff(&fluid.rhs, &expect) < 1e-13 * scale);
        let (dt, h) = fluid.advection_history().expect("history after a step");
        assert_eq!(dt, dt0);
        assert!(max_diff(h, &s0) < 1e-13 * s0.max_norm());
        // Then 3/2 S(u^1) - 1/2 S(u^0) at the same step, and
        // (1 + r/2) S(u^2) - (r/2) S(u^1), r = dt/dt_prev, at another.
        for (u_prev, u, dt) in [(&u0, &u1, dt0), (&u1, &u2, 0.6 * dt0)] {
            let r = dt / fluid.advection_history().unwrap().0;
            fluid.u = u.clone();
            fluid.begin(dt, Explicit::Trapezoidal);
            let (s, sp) = (advection_of(&g, u), advection_of(&g, u_prev));
            for c in 0..3 {
                for j in 0..g.cell_count() {
                    let n = (1.0 + 0.5 * r) * s.comps[c][j] - 0.5 * r * sp.comps[c][j];
                    expect.comps[c][j] = 2.0 * rho / dt * u.comps[c][j] - rho * n;
                }
            }
            let scale = expect.max_norm();
            let err = max_diff(&fluid.rhs, &expect);
            assert!(err < 1e-13 * scale, "r = {r}: {err:e} of {scale:e}");
            assert_eq!(fluid.advection_history().unwrap().0, dt);
        }
    }

    fn bits(f: &VectorField) -> Vec<u64> {
        f.comps.iter().flatten().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn the_fused_solves_are_bit_identical_to_the_separate_passes() {
        let (rho, mu, dt) = (1.3, 0.02, 0.01);
        let g = Grid::new(16, 10.0);
        let n = g.n;
        let mut seed = 7;
        let u = random_field(&g, &mut seed);
        let force = random_field(&g, &mut seed);
        for (threads, advection) in [(1, true), (2, true), (1, false)] {
            crate::testing::with_threads(threads, || {
                let params = FluidParams {
                    density: rho,
                    viscosity: mu,
                    advection,
                };
                let mut fused = FluidSolver::new(g, params);
                let mut separate = FluidSolver::new(g, params);
                for f in [&mut fused, &mut separate] {
                    f.enable_trapezoidal();
                    f.u = u.clone();
                }
                let add_force = |i: usize, plane: [&mut [f64]; 3]| {
                    for (p, f) in plane.into_iter().zip(&force.comps) {
                        let f = &f[i * n * n..(i + 1) * n * n];
                        p.iter_mut().zip(f).for_each(|(p, f)| *p += f);
                    }
                };
                // An Euler step, then a midpoint step (its predictor keeps
                // u^n, which the corrector needs), then three trapezoidal
                // steps (the first starts the advection history, the next
                // read it; the last at another step).
                for (which, dt) in [
                    (Explicit::Euler, dt),
                    (Explicit::Predictor, dt),
                    (Explicit::Corrector, dt),
                    (Explicit::Trapezoidal, dt),
                    (Explicit::Trapezoidal, dt),
                    (Explicit::Trapezoidal, 0.7 * dt),
                ] {
                    fused.transform_explicit_and_solve(dt, which, add_force);
                    separate.begin(dt, which);
                    for (r, f) in separate.rhs.comps.iter_mut().zip(&force.comps) {
                        r.iter_mut().zip(f).for_each(|(r, f)| *r += f);
                    }
                    separate.finish_step(which.solve_dt(dt));
                    if which.finishes_midpoint() {
                        fused.transform_velocity_and_finish_midpoint();
                        separate.finish_midpoint();
                    } else {
                        fused.transform_velocity();
                    }
                    assert_eq!(
                        bits(&fused.u),
                        bits(&separate.u),
                        "{which:?}, {threads} thread(s), advection {advection}"
                    );
                    let history = |f: &FluidSolver| {
                        f.advection_history().map(|(dt, h)| (dt.to_bits(), bits(h)))
                    };
                    assert_eq!(
                        history(&fused),
                        history(&separate),
                        "{which:?}, {threads} thread(s), advection {advection}: history"
                    );
                }
            });
        }
    }

    /// The pointwise solve as first written (a branch per cell, complex
    /// arithmetic): the reference the vectorized solve is held to.
    fn plane_reference(s: &PlaneSolver, m: usize, px: &mut [C64], py: &mut [C64], pz: &mut [C64]) {
        let n = s.n;
        let (gz, lz) = (s.gradient[m], s.laplacian[m]);
        for j in 0..n {
            let (gy, ly) = (s.gradient[j], s.laplacian[j]);
            for i in 0..n {
                let (gx, lx) = (s.gradient[i], s.laplacian[i]);
                let idx = j * n + i;
                let denom = s.scale / (s.rho_dt - s.mu * (lx + ly + lz));
                let g2 = gx * gx + gy * gy + gz * gz;
                let (a, b, c) = (px[idx], py[idx], pz[idx]);
                if g2 > 0.0 {
                    let dot = (a * gx + b * gy + c * gz) / g2;
                    px[idx] = (a - dot * gx) * denom;
                    py[idx] = (b - dot * gy) * denom;
                    pz[idx] = (c - dot * gz) * denom;
                } else {
                    px[idx] = a * denom;
                    py[idx] = b * denom;
                    pz[idx] = c * denom;
                }
            }
        }
    }

    #[test]
    fn the_vectorized_solve_is_bit_identical_to_the_plain_form() {
        let g = Grid::new(16, 10.0);
        let n = g.n;
        let fluid = fluid16(1.3, 0.02);
        let solve = PlaneSolver::new(
            fluid.kernels,
            &g,
            &fluid.params,
            0.01,
            &fluid.gradient_symbol,
            &fluid.laplacian_symbol,
        );
        let mut seed = 21;
        let mut plane = || -> Vec<C64> {
            (0..n * n)
                .map(|_| C64::new(lcg(&mut seed) - 0.5, lcg(&mut seed) - 0.5))
                .collect()
        };
        let bits = |p: &[C64]| -> Vec<(u64, u64)> {
            p.iter().map(|v| (v.re.to_bits(), v.im.to_bits())).collect()
        };
        // m = 0 and n/2 hold the cells where |ĝ| = 0 (no projection).
        for m in [0, 1, n / 2, n / 2 + 1] {
            let (mut x, mut y, mut z) = (plane(), plane(), plane());
            // A real field's self-conjugate modes have a zero imaginary
            // part, of either sign: the select must keep its sign.
            for p in [&mut x, &mut y, &mut z] {
                for idx in [0, n / 2, n / 2 * n, n / 2 * n + n / 2] {
                    p[idx].im = -0.0;
                }
            }
            let (mut fx, mut fy, mut fz) = (x.clone(), y.clone(), z.clone());
            let (mut rx, mut ry, mut rz) = (x, y, z);
            solve.plane(m, &mut fx, &mut fy, &mut fz);
            plane_reference(&solve, m, &mut rx, &mut ry, &mut rz);
            for (f, r) in [(&fx, &rx), (&fy, &ry), (&fz, &rz)] {
                assert_eq!(bits(f), bits(r), "plane {m}");
            }
        }
    }

    /// `a u - b S_h(u)` cell by cell with wrapped indices, the stencil's
    /// operations in [`advection_at`]'s order.
    fn naive_rhs(g: &Grid, u: &VectorField, a: f64, b: f64) -> VectorField {
        let n = g.n as i64;
        let k = 0.25 / g.h;
        let at =
            |c: usize, i: i64, j: i64, l: i64| u.comps[c][g.index(g.wrap(i), g.wrap(j), g.wrap(l))];
        let mut out = VectorField::zeros(g);
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    let v = [at(0, i, j, l), at(1, i, j, l), at(2, i, j, l)];
                    for q in 0..3 {
                        let (fxp, fxm) = (at(q, i + 1, j, l), at(q, i - 1, j, l));
                        let (fyp, fym) = (at(q, i, j + 1, l), at(q, i, j - 1, l));
                        let (fzp, fzm) = (at(q, i, j, l + 1), at(q, i, j, l - 1));
                        let adv = v[0] * (fxp - fxm) + v[1] * (fyp - fym) + v[2] * (fzp - fzm);
                        let div = (at(0, i + 1, j, l) * fxp - at(0, i - 1, j, l) * fxm)
                            + (at(1, i, j + 1, l) * fyp - at(1, i, j - 1, l) * fym)
                            + (at(2, i, j, l + 1) * fzp - at(2, i, j, l - 1) * fzm);
                        let s = k * (adv + div);
                        let idx = g.index(i as usize, j as usize, l as usize);
                        out.comps[q][idx] = a * v[q] - b * s;
                    }
                }
            }
        }
        out
    }

    #[test]
    fn the_advection_equals_the_stencil_cell_by_cell_bit_for_bit() {
        // 16³ and a grid whose rows are not a multiple of the vector width.
        for n in [16, 11] {
            let g = Grid::new(n, 10.0);
            let mut seed = 21;
            let u = random_field(&g, &mut seed);
            let mut out = VectorField::zeros(&g);
            advection_rhs(&g, &u, 3.0, 1.25, &mut out);
            assert_eq!(bits(&out), bits(&naive_rhs(&g, &u, 3.0, 1.25)), "{n}³");
        }
    }

    /// The right-hand side of terms `t` plane by plane through `plane`.
    fn rhs_by(
        g: &Grid,
        t: &Terms,
        plane: impl Fn(&Grid, &Terms, usize, [&mut [f64]; 3]),
    ) -> VectorField {
        let n = g.n;
        let mut out = VectorField::zeros(g);
        let [px, py, pz] = &mut out.comps;
        for (i, ((px, py), pz)) in px
            .chunks_mut(n * n)
            .zip(py.chunks_mut(n * n))
            .zip(pz.chunks_mut(n * n))
            .enumerate()
        {
            plane(g, t, i, [px, py, pz]);
        }
        out
    }

    #[test]
    fn every_compiled_form_of_the_right_hand_side_is_bit_identical_to_the_portable_one() {
        let g = Grid::new(16, 10.0);
        let mut seed = 12;
        let u = random_field(&g, &mut seed);
        let s = random_field(&g, &mut seed);
        let h0 = random_field(&g, &mut seed);
        type Form = fn(&Grid, &Terms, usize, [&mut [f64]; 3]);
        let mut forms: Vec<(&str, Form)> = vec![("dispatched", |g, t, i, o| {
            rhs_plane(VectorKernels::detected(), g, t, i, o)
        })];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has AVX2 (checked just above).
                forms.push(("avx2", |g, t, i, o| unsafe { rhs_plane_avx2(g, t, i, o) }));
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the processor has AVX-512F (checked just above).
                forms.push(("avx512", |g, t, i, o| unsafe {
                    rhs_plane_avx512(g, t, i, o)
                }));
            }
        }
        // Plain, added, and kept with and without the extrapolation.
        for case in 0..4 {
            let run = |form: Form| {
                let mut h = h0.clone();
                let t = Terms {
                    a: 7.0,
                    b: Some(1.5),
                    u: &u,
                    add: (case == 1).then_some((3.0, &s)),
                    keep: (case >= 2)
                        .then(|| ((case == 3).then_some(0.75), PlanesMut::of(&mut h, g.n))),
                };
                let out = rhs_by(&g, &t, form);
                (bits(&out), bits(&h))
            };
            let portable = run(rhs_plane_body);
            for (name, form) in &forms {
                assert!(run(*form) == portable, "{name}, case {case}");
            }
        }
    }

    #[test]
    fn without_advection_the_right_hand_side_is_the_scaled_velocity() {
        let g = Grid::new(16, 10.0);
        let mut seed = 8;
        let mut fluid = fluid16_with(2.0, 1.0, false);
        fluid.u = random_field(&g, &mut seed);
        fluid.begin(0.5, Explicit::Euler);
        for (r, u) in fluid.rhs.comps.iter().zip(&fluid.u.comps) {
            for (r, u) in r.iter().zip(u) {
                assert_eq!(*r, 4.0 * u);
            }
        }
    }

    #[test]
    fn skew_symmetric_advection_does_no_work_and_conserves_momentum() {
        let g = Grid::new(16, 10.0);
        let mut seed = 5;
        // A discretely divergence-free field: project a random one.
        let mut fluid = fluid16_with(1.0, 0.0, true);
        *fluid.rhs_mut() = random_field(&g, &mut seed);
        fluid.finish_step(1.0);
        let u = fluid.velocity().clone();
        let mut s = VectorField::zeros(&g);
        // out = 0·u - (-1)·S(u) = S(u)
        advection_rhs(&g, &u, 0.0, -1.0, &mut s);
        let work: f64 = (0..3)
            .map(|c| {
                u.comps[c]
                    .iter()
                    .zip(&s.comps[c])
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
            })
            .sum();
        let scale: f64 = s
            .comps
            .iter()
            .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
            .sum();
        assert!(
            work.abs() < 1e-13 * scale,
            "Σ u·S(u) = {work} (scale {scale})"
        );
        for m in s.sums() {
            assert!(m.abs() < 1e-13 * scale, "Σ S(u) = {m}");
        }
    }
}
