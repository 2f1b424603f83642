//! Two whole-solver identities on small grids:
//! - the energy budget: the total energy (elastic + fluid kinetic) falls at
//!   the rate of viscous dissipation, dE/dt = −μ Σ |∇_h u|² h³ (skew-
//!   symmetric advection does no work, spreading and interpolation are
//!   adjoint), to first order in dt for `euler` and to second order for
//!   `midpoint` and `trapezoidal`;
//! - translation by whole cells: a rod moved by an integer number of cells
//!   follows the same trajectory, moved.

use glam::DVec3;
use ibrod::grid::{Grid, VectorField};
use ibrod::model::{Model, ModelConfig, RodGeometry, Scheme};
use ibrod::rod::RodMaterial;

fn config(scheme: Scheme, offset: DVec3) -> ModelConfig {
    ModelConfig {
        grid: Grid::new(16, 10.0),
        kernel_cells: 1,
        material: RodMaterial {
            intrinsic: DVec3::new(0.0, 0.0, 4.0 * std::f64::consts::PI),
            ..RodMaterial::default()
        },
        geometry: RodGeometry {
            points: 24,
            perturbation: 1e-2,
            offset,
            ..RodGeometry::default()
        },
        scheme,
        ..ModelConfig::default()
    }
}

/// `μ Σ_j Σ_d |(u_{j+e_d} − u_j)/h|² h³`: the dissipation of the 7-point
/// Laplacian, `−μ ⟨u, L_h u⟩ h³`, written with forward differences.
fn dissipation(g: &Grid, u: &VectorField, mu: f64) -> f64 {
    let n = g.n;
    let mut sum = 0.0;
    for c in &u.comps {
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    let v = c[g.index(i, j, l)];
                    for w in [
                        c[g.index((i + 1) % n, j, l)],
                        c[g.index(i, (j + 1) % n, l)],
                        c[g.index(i, j, (l + 1) % n)],
                    ] {
                        sum += (w - v) * (w - v);
                    }
                }
            }
        }
    }
    mu * sum / (g.h * g.h) * g.cell_volume()
}

/// Relative budget residual `(ΔE + ∫D dt) / |ΔE|` over `[0, t]` at step `dt`.
fn budget_error(scheme: Scheme, dt: f64, t: f64) -> f64 {
    let cfg = config(scheme, DVec3::ZERO);
    let mu = cfg.fluid.viscosity;
    let mut m = Model::new(cfg);
    let energy = |m: &Model| m.elastic_energy().total() + m.kinetic_energy().expect("grid");
    let e0 = energy(&m);
    let mut dissipated = 0.0;
    let mut d_prev = dissipation(&cfg.grid, m.fluid().expect("grid").velocity(), mu);
    let steps = (t / dt).round() as usize;
    for _ in 0..steps {
        m.step(dt);
        let d = dissipation(&cfg.grid, m.fluid().expect("grid").velocity(), mu);
        dissipated += 0.5 * (d + d_prev) * dt;
        d_prev = d;
    }
    let de = energy(&m) - e0;
    assert!(de < 0.0, "the energy must fall: ΔE = {de}");
    (de + dissipated) / de.abs()
}

#[test]
fn the_total_energy_falls_at_the_rate_of_viscous_dissipation() {
    let t = 0.4;
    for scheme in Scheme::ALL {
        let errors: Vec<f64> = [0.004, 0.002, 0.001]
            .iter()
            .map(|&dt| budget_error(scheme, dt, t))
            .collect();
        eprintln!(
            "{}: budget error at dt 0.004, 0.002, 0.001: {errors:?}",
            scheme.name()
        );
        match scheme {
            // Crank-Nicolson viscosity with a second-order coupling: the
            // budget closes to 1e-4. The residual is `r0 + C dt²`, with an
            // offset r0 ≈ 4.2e-5 that does not move with the step (the
            // same for both schemes, and with the dissipation taken at the
            // mean velocity of each step instead), so the differences of
            // successive residuals shrink by 4 per halving.
            Scheme::Midpoint | Scheme::Trapezoidal => {
                assert!(errors.iter().all(|e| e.abs() < 1e-3), "{errors:?}");
                let ratio = (errors[0] - errors[1]) / (errors[1] - errors[2]);
                eprintln!(
                    "{}: ratio of successive differences {ratio:.2}",
                    scheme.name()
                );
                assert!((3.2..5.0).contains(&ratio), "{}: {ratio}", scheme.name());
            }
            // First order: the residual is the scheme's time error.
            Scheme::Euler => {
                let errors: Vec<f64> = errors.iter().map(|e| e.abs()).collect();
                assert!(errors[2] < 0.2, "{errors:?}");
                for w in errors.windows(2) {
                    assert!(w[1] < w[0] / 1.5, "no convergence: {errors:?}");
                }
            }
        }
    }
}

#[test]
fn a_rod_moved_by_whole_cells_follows_the_same_trajectory_moved() {
    let h = 10.0 / 16.0;
    let shift = DVec3::new(2.0 * h, -h, 3.0 * h);
    for scheme in Scheme::ALL {
        let mut a = Model::new(config(scheme, DVec3::ZERO));
        let mut b = Model::new(config(scheme, shift));
        for _ in 0..60 {
            a.step(0.01);
            b.step(0.01);
        }
        let moved: f64 = a
            .rod()
            .positions
            .iter()
            .map(|x| x.length())
            .fold(0.0, f64::max);
        for (k, (xa, xb)) in a.rod().positions.iter().zip(&b.rod().positions).enumerate() {
            let d = (*xb - shift - *xa).length();
            assert!(
                d < 1e-11 * moved,
                "{}: point {k} differs by {d:e}",
                scheme.name()
            );
        }
        for (da, db) in a.rod().triads.iter().zip(&b.rod().triads) {
            assert!((*da - *db).to_cols_array().iter().all(|v| v.abs() < 1e-11));
        }
        let (ea, eb) = (a.elastic_energy().total(), b.elastic_energy().total());
        assert!(
            (ea - eb).abs() < 1e-11 * ea,
            "{}: {ea} vs {eb}",
            scheme.name()
        );
    }
}
