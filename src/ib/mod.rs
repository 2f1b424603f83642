//! Fluid-rod coupling: spreading of force and torque, interpolation of
//! velocity and angular velocity (docs/method.md §3-4, paper eqs. 13-15).
//!
//! Both directions use the same per-point [`Stencils`] (kernel values and
//! their centred differences) and the same minimum-image wrap, so they are
//! adjoint: `<S q, U> h³ = <q, J U>`. The curl in `f = S g + ½ D0 × (S m)` and
//! in `W = J(½ D0 × u)` is moved onto the kernel by summation by parts on the
//! periodic grid (`Σ (D0 a) b = -Σ a (D0 b)`), which is algebraically the same
//! operator as differencing the spread field and touches only the kernel's
//! support plus one cell.

pub mod kernel;

use crate::grid::{Grid, VectorField};
use glam::DVec3;
pub use kernel::{phi4, Kernel};
use rayon::prelude::*;

/// Per-point kernel weights along each axis, computed once per step at `X^n`
/// and shared by spreading and interpolation.
#[derive(Clone, Debug)]
pub struct Stencils {
    width: usize,
    /// First (unwrapped) grid index of each point's stencil per axis.
    start: Vec<[i64; 3]>,
    /// The wrapped grid index of each cell `start + a` of each point's
    /// stencil, per point and axis (laid out as `weight`): spreading and
    /// interpolation read them instead of wrapping each index again (a
    /// wrap is an integer division).
    cells: Vec<usize>,
    /// `φ((j h - X_d)/c)/c` for `j = start..start+width`, per point and axis.
    weight: Vec<f64>,
    /// Centred difference `(w_{j+1} - w_{j-1}) / 2h` of `weight`.
    slope: Vec<f64>,
    /// Scratch row of kernel values one wider on each side.
    row: Vec<f64>,
    /// The stencil cells by x plane: plane `i`'s entries are
    /// `by_plane[plane_start[i]..plane_start[i + 1]]`, each a point `k` and
    /// the cell `a` of its x stencil that is plane `i`, in the order of `k`
    /// then `a` (the order a scan over the points finds them in), so that
    /// spreading onto one plane visits only the points that reach it.
    by_plane: Vec<(u32, u32)>,
    /// `n + 1` offsets into `by_plane`.
    plane_start: Vec<usize>,
}

impl Stencils {
    /// Storage for `points` points with `kernel` on `grid` (allocates once).
    pub fn new(grid: &Grid, kernel: &Kernel, points: usize) -> Self {
        let width = kernel.stencil();
        Stencils {
            width,
            start: vec![[0; 3]; points],
            cells: vec![0; points * 3 * width],
            weight: vec![0.0; points * 3 * width],
            slope: vec![0.0; points * 3 * width],
            row: vec![0.0; width + 2],
            by_plane: vec![(0, 0); points * width],
            plane_start: vec![0; grid.n + 1],
        }
    }

    /// Number of points the stencils are sized for.
    pub fn points(&self) -> usize {
        self.start.len()
    }

    /// Evaluates the kernel around each position (docs/method.md §3).
    pub fn update(&mut self, grid: &Grid, kernel: &Kernel, positions: &[DVec3]) {
        debug_assert_eq!(positions.len(), self.start.len());
        let w = self.width;
        let half = 2 * kernel.width_cells as i64;
        let inv2h = 0.5 / grid.h;
        for (k, x) in positions.iter().enumerate() {
            for d in 0..3 {
                let xd = x[d];
                let start = (xd / grid.h).floor() as i64 - half;
                self.start[k][d] = start;
                for (a, r) in self.row.iter_mut().enumerate() {
                    let j = start - 1 + a as i64;
                    *r = kernel.weight_1d(j as f64 * grid.h - xd);
                }
                let base = (k * 3 + d) * w;
                for a in 0..w {
                    self.cells[base + a] = grid.wrap(start + a as i64);
                    self.weight[base + a] = self.row[a + 1];
                    self.slope[base + a] = (self.row[a + 2] - self.row[a]) * inv2h;
                }
            }
        }
        self.index_planes(grid);
    }

    /// Sorts the points' x stencil cells by plane into `by_plane` (a
    /// counting sort, stable: within a plane, in the order of `k` then `a`).
    fn index_planes(&mut self, grid: &Grid) {
        let (w, n) = (self.width, grid.n);
        assert_eq!(
            self.plane_start.len(),
            n + 1,
            "Stencils made for another grid"
        );
        let start = &mut self.plane_start;
        start.fill(0);
        for k in 0..self.start.len() {
            for &i in &self.cells[k * 3 * w..k * 3 * w + w] {
                start[i + 1] += 1;
            }
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        // Fill each plane from its start, which moves up to the next
        // plane's; shifted back down after.
        for k in 0..self.start.len() {
            for (a, &i) in self.cells[k * 3 * w..k * 3 * w + w].iter().enumerate() {
                self.by_plane[start[i]] = (k as u32, a as u32);
                start[i] += 1;
            }
        }
        for i in (0..n).rev() {
            start[i + 1] = start[i];
        }
        start[0] = 0;
    }

    /// The wrapped grid indices of point `k`'s stencil along axis `d`.
    #[inline]
    fn axis_cells(&self, k: usize, d: usize) -> &[usize] {
        let base = (k * 3 + d) * self.width;
        &self.cells[base..base + self.width]
    }

    #[inline]
    fn axis(&self, k: usize, d: usize) -> (&[f64], &[f64]) {
        let base = (k * 3 + d) * self.width;
        (
            &self.weight[base..base + self.width],
            &self.slope[base..base + self.width],
        )
    }

    /// Adds `Σ_k g_k δ_c(x - X_k) + ½ Σ_k ∇δ_c(x - X_k) × m_k` to `field`
    /// (docs/method.md §4 step 2; paper eq. 13 with the nodal loads of §2).
    /// Either slice may be empty to spread force or torque alone.
    pub fn spread(&self, grid: &Grid, force: &[DVec3], torque: &[DVec3], field: &mut VectorField) {
        let n = grid.n;
        let [fx, fy, fz] = &mut field.comps;
        let planes = fx
            .chunks_exact_mut(n * n)
            .zip(fy.chunks_exact_mut(n * n))
            .zip(fz.chunks_exact_mut(n * n));
        for (i, ((px, py), pz)) in planes.enumerate() {
            self.spread_plane(grid, force, torque, i, [px, py, pz]);
        }
    }

    /// [`Stencils::spread`] restricted to x plane `i`, whose `n²` values of
    /// each component `plane` holds: the points whose stencil reaches plane
    /// `i` add their terms there, point after point, so that every cell
    /// receives the same terms in the same order as from a spread over the
    /// whole field (the same sum, bit for bit). A plane can thus take its
    /// force while it is in cache (the fused right-hand side of
    /// [`crate::fluid::FluidSolver::transform_explicit_and_solve`]).
    pub fn spread_plane(
        &self,
        grid: &Grid,
        force: &[DVec3],
        torque: &[DVec3],
        i: usize,
        plane: [&mut [f64]; 3],
    ) {
        self.spread_plane_weighted(grid, force, torque, 1.0, i, plane);
    }

    /// [`Stencils::spread_plane`] of the loads times `weight` (each load
    /// scaled before it is spread, so that `weight = 1` is the same
    /// arithmetic as the unweighted spread): the trapezoidal scheme spreads
    /// half of each of its two states' loads.
    pub fn spread_plane_weighted(
        &self,
        grid: &Grid,
        force: &[DVec3],
        torque: &[DVec3],
        weight: f64,
        i: usize,
        [fx, fy, fz]: [&mut [f64]; 3],
    ) {
        let w = self.width;
        let n = grid.n;
        let hits = &self.by_plane[self.plane_start[i]..self.plane_start[i + 1]];
        for &(k, a) in hits {
            let (k, a) = (k as usize, a as usize);
            let g = force.get(k).copied().unwrap_or(DVec3::ZERO) * weight;
            let m = torque.get(k).copied().unwrap_or(DVec3::ZERO) * (0.5 * weight);
            let (wx, sx) = self.axis(k, 0);
            let (wy, sy) = self.axis(k, 1);
            let (wz, sz) = self.axis(k, 2);
            let (ys, zs) = (self.axis_cells(k, 1), self.axis_cells(k, 2));
            let term = |wxy: f64, sxy: f64, wsy: f64, c: usize| {
                let delta = wxy * wz[c];
                let grad = DVec3::new(sxy * wz[c], wsy * wz[c], wxy * sz[c]);
                g * delta + grad.cross(m)
            };
            // The z cells in one run (the stencil does not wrap in z):
            // the cells' terms side by side, which vectorizes.
            let z0 = zs[0];
            let run = zs[w - 1] == z0 + w - 1;
            for b in 0..w {
                let row = ys[b] * n;
                let (wxy, sxy, wsy) = (wx[a] * wy[b], sx[a] * wy[b], wx[a] * sy[b]);
                if run {
                    let cells = row + z0..row + z0 + w;
                    let (ox, oy, oz) = (
                        &mut fx[cells.clone()],
                        &mut fy[cells.clone()],
                        &mut fz[cells],
                    );
                    for c in 0..w {
                        let v = term(wxy, sxy, wsy, c);
                        ox[c] += v.x;
                        oy[c] += v.y;
                        oz[c] += v.z;
                    }
                } else {
                    for (c, z) in zs.iter().enumerate() {
                        let v = term(wxy, sxy, wsy, c);
                        let idx = row + z;
                        fx[idx] += v.x;
                        fy[idx] += v.y;
                        fz[idx] += v.z;
                    }
                }
            }
        }
    }

    /// Interpolates `U_k = Σ_j u(x_j) δ_c(x_j - X_k) h³` and
    /// `W_k = Σ_j (½ D0 × u)(x_j) δ_c(x_j - X_k) h³` (docs/method.md §4 step 4,
    /// paper eqs. 14-15), writing into `velocity` and `spin` (either may be
    /// empty). Points are independent, so they are shared among the
    /// threads; each sum runs in the same order, so the bits do not depend
    /// on the thread count.
    pub fn interpolate(
        &self,
        grid: &Grid,
        field: &VectorField,
        velocity: &mut [DVec3],
        spin: &mut [DVec3],
    ) {
        let h3 = grid.cell_volume();
        let point = |k: usize| self.interpolate_point(grid, field, k);
        match (velocity.is_empty(), spin.is_empty()) {
            (false, false) => velocity
                .par_iter_mut()
                .zip(spin.par_iter_mut())
                .enumerate()
                .for_each(|(k, (v, s))| {
                    let (vel, rot) = point(k);
                    *v = vel * h3;
                    *s = rot * (0.5 * h3);
                }),
            (false, true) => velocity
                .par_iter_mut()
                .enumerate()
                .for_each(|(k, v)| *v = point(k).0 * h3),
            (true, false) => spin
                .par_iter_mut()
                .enumerate()
                .for_each(|(k, s)| *s = point(k).1 * (0.5 * h3)),
            (true, true) => {}
        }
    }

    /// The unscaled sums `Σ u δ` and `Σ u × ∇δ` of point `k`.
    fn interpolate_point(&self, grid: &Grid, field: &VectorField, k: usize) -> (DVec3, DVec3) {
        let w = self.width;
        let n = grid.n;
        let [ux, uy, uz] = &field.comps;
        let (wx, sx) = self.axis(k, 0);
        let (wy, sy) = self.axis(k, 1);
        let (wz, sz) = self.axis(k, 2);
        let (xs, ys, zs) = (
            self.axis_cells(k, 0),
            self.axis_cells(k, 1),
            self.axis_cells(k, 2),
        );
        let mut vel = DVec3::ZERO;
        let mut rot = DVec3::ZERO;
        for a in 0..w {
            for b in 0..w {
                let row = (xs[a] * n + ys[b]) * n;
                let (wxy, sxy, wsy) = (wx[a] * wy[b], sx[a] * wy[b], wx[a] * sy[b]);
                for c in 0..w {
                    let idx = row + zs[c];
                    let u = DVec3::new(ux[idx], uy[idx], uz[idx]);
                    let delta = wxy * wz[c];
                    let grad = DVec3::new(sxy * wz[c], wsy * wz[c], wxy * sz[c]);
                    vel += u * delta;
                    rot += u.cross(grad);
                }
            }
        }
        (vel, rot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::testing::lcg;

    #[test]
    fn kernel_moments_hold_for_integer_widths() {
        let grid = Grid::new(32, 10.0);
        let mut seed = 7;
        for cells in [1, 2, 4] {
            let kernel = Kernel::new(cells, grid.h);
            for _ in 0..20 {
                let x = DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)) * grid.side;
                let mut st = Stencils::new(&grid, &kernel, 1);
                st.update(&grid, &kernel, &[x]);
                for d in 0..3 {
                    let (w, _) = st.axis(0, d);
                    let s0 = st.start[0][d];
                    let sum: f64 = w.iter().sum::<f64>() * grid.h;
                    let first: f64 = w
                        .iter()
                        .enumerate()
                        .map(|(a, v)| ((s0 + a as i64) as f64 * grid.h - x[d]) * v)
                        .sum::<f64>()
                        * grid.h;
                    assert!((sum - 1.0).abs() < 1e-13, "c={cells}h: Σδh = {sum}");
                    assert!(first.abs() < 1e-13, "c={cells}h: first moment {first}");
                }
            }
        }
    }

    #[test]
    fn kernel_sum_of_squares_is_position_independent() {
        // Peskin's third condition: Σ φ(r-j)² = 3/8 for all r.
        for t in 0..50 {
            let r = t as f64 / 50.0;
            let s: f64 = (-3..=3).map(|j| phi4(r - j as f64).powi(2)).sum();
            assert!((s - 0.375).abs() < 1e-14);
        }
    }

    /// `m` vectors with components uniform in `[offset, offset + scale)`.
    fn random_vectors(m: usize, seed: &mut u64, scale: f64, offset: f64) -> Vec<DVec3> {
        (0..m)
            .map(|_| DVec3::new(lcg(seed), lcg(seed), lcg(seed)) * scale + offset)
            .collect()
    }

    /// A field with components uniform in `[-0.5, 0.5)`.
    fn random_field(grid: &Grid, seed: &mut u64) -> VectorField {
        let mut u = VectorField::zeros(grid);
        for c in &mut u.comps {
            c.iter_mut().for_each(|v| *v = lcg(seed) - 0.5);
        }
        u
    }

    /// Spreads point after point over the whole field, each point's cells
    /// in stencil order (the terms written as in
    /// [`Stencils::spread_plane_weighted`]): every cell receives its terms
    /// in the order of the points.
    fn spread_point_by_point(
        st: &Stencils,
        grid: &Grid,
        force: &[DVec3],
        torque: &[DVec3],
    ) -> VectorField {
        let (w, n) = (st.width, grid.n);
        let mut f = VectorField::zeros(grid);
        for k in 0..st.points() {
            let (g, m) = (force[k] * 1.0, torque[k] * (0.5 * 1.0));
            let [(wx, sx), (wy, sy), (wz, sz)] = [0, 1, 2].map(|d| st.axis(k, d));
            let [xs, ys, zs] = [0, 1, 2].map(|d| st.axis_cells(k, d));
            for a in 0..w {
                for b in 0..w {
                    let (wxy, sxy, wsy) = (wx[a] * wy[b], sx[a] * wy[b], wx[a] * sy[b]);
                    for c in 0..w {
                        let delta = wxy * wz[c];
                        let grad = DVec3::new(sxy * wz[c], wsy * wz[c], wxy * sz[c]);
                        let v = g * delta + grad.cross(m);
                        let idx = (xs[a] * n + ys[b]) * n + zs[c];
                        f.comps[0][idx] += v.x;
                        f.comps[1][idx] += v.y;
                        f.comps[2][idx] += v.z;
                    }
                }
            }
        }
        f
    }

    #[test]
    fn spreading_plane_by_plane_adds_each_cells_terms_in_the_order_of_the_points() {
        let mut seed = 5;
        // A stencil narrower than the grid, and one wider (six cells on a
        // grid of four: a point reaches some planes twice).
        for (n, cells, m) in [(16, 1, 40), (16, 2, 40), (4, 1, 7)] {
            let grid = Grid::new(n, 10.0);
            let kernel = Kernel::new(cells, grid.h);
            // Points on both sides of the box's faces (their stencils wrap),
            // several in one plane.
            let pos = random_vectors(m, &mut seed, 14.0, -2.0);
            let g = random_vectors(m, &mut seed, 1.0, -0.5);
            let t = random_vectors(m, &mut seed, 1.0, -0.5);
            let mut st = Stencils::new(&grid, &kernel, m);
            st.update(&grid, &kernel, &pos);
            let mut f = VectorField::zeros(&grid);
            st.spread(&grid, &g, &t, &mut f);
            let reference = spread_point_by_point(&st, &grid, &g, &t);
            for d in 0..3 {
                let bits =
                    |f: &VectorField| f.comps[d].iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&f),
                    bits(&reference),
                    "n = {n}, c = {cells}h, component {d}"
                );
            }
            // Moved, the index follows.
            let moved: Vec<DVec3> = pos
                .iter()
                .map(|x| *x + DVec3::new(3.3, -1.7, 0.4))
                .collect();
            st.update(&grid, &kernel, &moved);
            let mut f = VectorField::zeros(&grid);
            st.spread(&grid, &g, &t, &mut f);
            let reference = spread_point_by_point(&st, &grid, &g, &t);
            assert!(f == reference, "n = {n}, c = {cells}h, moved");
        }
    }

    #[test]
    fn spreading_and_interpolation_are_adjoint_and_conserve_force() {
        let grid = Grid::new(16, 10.0);
        let mut seed = 11;
        for cells in [1, 2] {
            let kernel = Kernel::new(cells, grid.h);
            let m = 9;
            let pos = random_vectors(m, &mut seed, 14.0, -2.0);
            let g = random_vectors(m, &mut seed, 1.0, -0.5);
            let t = random_vectors(m, &mut seed, 1.0, -0.5);
            let u = random_field(&grid, &mut seed);
            let mut st = Stencils::new(&grid, &kernel, m);
            st.update(&grid, &kernel, &pos);
            let mut f = VectorField::zeros(&grid);
            st.spread(&grid, &g, &t, &mut f);
            let mut vel = vec![DVec3::ZERO; m];
            let mut spin = vec![DVec3::ZERO; m];
            st.interpolate(&grid, &u, &mut vel, &mut spin);
            let grid_side: f64 = (0..3)
                .map(|d| {
                    f.comps[d]
                        .iter()
                        .zip(&u.comps[d])
                        .map(|(a, b)| a * b)
                        .sum::<f64>()
                })
                .sum::<f64>()
                * grid.cell_volume();
            let rod_side: f64 = (0..m).map(|k| g[k].dot(vel[k]) + t[k].dot(spin[k])).sum();
            assert!(
                (grid_side - rod_side).abs() < 1e-12 * rod_side.abs().max(1.0),
                "{grid_side} vs {rod_side}"
            );
            let total: DVec3 = g.iter().sum();
            let spread_total = DVec3::from_array(f.sums()) * grid.cell_volume();
            assert!((total - spread_total).length() < 1e-12);
        }
    }

    #[test]
    fn interpolation_is_the_same_alone_together_and_on_two_threads() {
        let grid = Grid::new(16, 10.0);
        let kernel = Kernel::new(2, grid.h);
        let mut seed = 31;
        let m = 9;
        let pos = random_vectors(m, &mut seed, grid.side, 0.0);
        let u = random_field(&grid, &mut seed);
        let mut st = Stencils::new(&grid, &kernel, m);
        st.update(&grid, &kernel, &pos);
        let run = |threads: usize, want_vel: bool, want_spin: bool| {
            let mut vel = vec![DVec3::ZERO; if want_vel { m } else { 0 }];
            let mut spin = vec![DVec3::ZERO; if want_spin { m } else { 0 }];
            crate::testing::with_threads(threads, || {
                st.interpolate(&grid, &u, &mut vel, &mut spin)
            });
            (vel, spin)
        };
        let (vel, spin) = run(1, true, true);
        assert!(vel.iter().chain(&spin).all(|v| v.length() > 0.0));
        assert_eq!(run(2, true, true), (vel.clone(), spin.clone()));
        assert_eq!(run(2, true, false), (vel, vec![]));
        assert_eq!(run(2, false, true), (vec![], spin));
    }

    #[test]
    fn spread_torque_curl_matches_differenced_field() {
        // ½ ∇δ × m spread directly equals ½ D0 × (S m) differenced on the grid.
        let grid = Grid::new(16, 10.0);
        let kernel = Kernel::new(1, grid.h);
        let pos = [DVec3::new(4.3, 5.1, 6.7)];
        let m = [DVec3::new(0.3, -0.7, 0.2)];
        let mut st = Stencils::new(&grid, &kernel, 1);
        st.update(&grid, &kernel, &pos);
        let mut direct = VectorField::zeros(&grid);
        st.spread(&grid, &[], &m, &mut direct);
        let mut tq = VectorField::zeros(&grid);
        st.spread(&grid, &m, &[], &mut tq);
        let n = grid.n as i64;
        let at = |c: &[f64], i: i64, j: i64, l: i64| {
            c[grid.index(grid.wrap(i), grid.wrap(j), grid.wrap(l))]
        };
        let mut worst: f64 = 0.0;
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    let d = |c: usize, ax: usize| {
                        let e = [(ax == 0) as i64, (ax == 1) as i64, (ax == 2) as i64];
                        (at(&tq.comps[c], i + e[0], j + e[1], l + e[2])
                            - at(&tq.comps[c], i - e[0], j - e[1], l - e[2]))
                            / (2.0 * grid.h)
                    };
                    let curl =
                        DVec3::new(d(2, 1) - d(1, 2), d(0, 2) - d(2, 0), d(1, 0) - d(0, 1)) * 0.5;
                    let idx = grid.index(i as usize, j as usize, l as usize);
                    let got = DVec3::new(
                        direct.comps[0][idx],
                        direct.comps[1][idx],
                        direct.comps[2][idx],
                    );
                    worst = worst.max((got - curl).length());
                }
            }
        }
        assert!(worst < 1e-14, "{worst}");
    }
}
