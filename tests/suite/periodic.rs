//! Creeping flow in the periodic box (`fluid.model = "stokes-periodic"`,
//! docs/stokes.md) against what it must equal:
//! - the steady state of the grid's own unsteady fluid (the immersed
//!   boundary rod of `ibrod calibrate`, held still under uniform loads);
//! - unbounded creeping flow as the box grows: the periodic images slow a
//!   rod by `O(1/Lb)` (Hasimoto 1959);
//! - the energy budget: the elastic energy falls at the rate the loads do
//!   work on the fluid, `dE/dt = -Σ (g·U + m·W) ≤ 0`, to the scheme's order;
//! - a buckling closed ring keeps Lk = Tw + Wr, and Michell's threshold
//!   separates a stable ring from one that buckles;
//! - the paper's inertial grid at μ = 100, where the Reynolds number is
//!   about 1e-4.

use crate::common;

use glam::DVec3;
use ibrod::model::engine::{Engine, Velocities};
use ibrod::model::periodic::PeriodicStokesEngine;
use ibrod::model::timing::Timer;
use ibrod::model::{FluidModel, Model, ModelConfig, RodGeometry, Scheme};
use ibrod::rod::RodMaterial;
use ibrod::run::{run_scene, RunOptions};
use ibrod::scene::Scene;
use ibrod::study::calibrate::{box_drag, periodic_drag, stokes_drag, CalibrateOptions};
use ibrod::study::ring::{michell_threshold, run_ring};
use std::f64::consts::PI;

/// The calibration's rod (6 cm, 120 points, μ = 100) at `h = c = 10/32 cm`.
fn coarse() -> CalibrateOptions {
    CalibrateOptions {
        mesh_width: 10.0 / 32.0,
        steps: 80,
        ..CalibrateOptions::default()
    }
}

#[test]
fn the_periodic_creeping_flow_is_the_steady_state_of_the_grid_fluid() {
    // The grid fluid without advection, run to its steady state under the
    // rod's uniform loads (80 backward-Euler steps of the box's viscous
    // time), against one solve of the steady equations.
    let o = coarse();
    let grid = box_drag(&o, 10.0);
    let steady = periodic_drag(&o, 10.0);
    let (a, b) = (grid.mobilities, steady);
    eprintln!(
        "grid fluid at rest after 80 steps {a:?} (unsteadiness {:.1e}); one steady solve {b:?}",
        grid.unsteadiness
    );
    for (what, x, y) in [
        ("sideways", a.sideways, b.sideways),
        ("axial", a.axial, b.axial),
        ("spin", a.spin, b.spin),
    ] {
        let e = (x / y - 1.0).abs();
        assert!(e < 1e-3, "{what}: {x:e} against {y:e} ({e:.1e})");
    }
}

#[test]
fn the_periodic_correction_falls_like_one_over_the_box() {
    // Boxes of 10, 20 and 40 cm at the same h and c (32³, 64³, 128³): each
    // doubling takes half the previous correction off the sideways drag,
    // and the extrapolation to no box is unbounded creeping flow with the
    // calibrated blob ε = 1.73 c.
    let o = coarse();
    let m: Vec<f64> = [10.0, 20.0, 40.0]
        .iter()
        .map(|&side| periodic_drag(&o, side).sideways * o.viscosity)
        .collect();
    let ratio = (m[1] - m[0]) / (m[2] - m[1]);
    let unbounded = m[2] + (m[2] - m[1]);
    let blob = ibrod::stokes::BLOB_PER_KERNEL_WIDTH * o.mesh_width;
    let free = stokes_drag(&o, blob).sideways * o.viscosity;
    eprintln!("μ m⊥ in boxes of 10, 20, 40 cm: {m:?}; ratio {ratio:.3}; extrapolated {unbounded:.4}, free space {free:.4}");
    assert!(m[0] < m[1] && m[1] < m[2], "the images slow the rod: {m:?}");
    assert!(
        (ratio - 2.0).abs() < 0.15,
        "the correction falls as 1/L^{:.2}",
        ratio.log2()
    );
    assert!(
        (unbounded / free - 1.0).abs() < 0.03,
        "{unbounded} against {free}"
    );
}

/// A twisted open rod of 16 points in the periodic box of 16³ at μ = 1.
fn config(scheme: Scheme) -> ModelConfig {
    ModelConfig {
        grid: ibrod::grid::Grid::new(16, 10.0),
        material: RodMaterial {
            intrinsic: DVec3::new(0.0, 0.0, 4.0 * PI),
            ..RodMaterial::default()
        },
        geometry: RodGeometry {
            points: 24,
            perturbation: 1e-2,
            noise: 1e-2,
            ..RodGeometry::default()
        },
        fluid: ibrod::fluid::FluidParams {
            viscosity: 1.0,
            ..Default::default()
        },
        scheme,
        fluid_model: FluidModel::StokesPeriodic,
        ..ModelConfig::default()
    }
}

/// `Σ (g·U + m·W)` of the model's current state, by an engine of its own.
fn dissipation(m: &Model, engine: &mut PeriodicStokesEngine) -> f64 {
    let (rod, loads) = (m.rod(), m.loads());
    let mut v = Velocities::zeros(rod.n_points());
    engine.velocities_now(&rod.positions, loads, &mut v, &mut Timer::default());
    loads
        .force
        .iter()
        .zip(&v.linear)
        .chain(loads.torque.iter().zip(&v.angular))
        .map(|(a, b)| a.dot(*b))
        .sum()
}

/// `(ΔE + ∫ P dt) / |ΔE|` over `[0, t]` at step `dt`, checking that the
/// power is never negative and the energy falls every step.
fn budget_residual(scheme: Scheme, dt: f64, t: f64) -> f64 {
    let cfg = config(scheme);
    let mut m = Model::new(cfg);
    let mut engine = PeriodicStokesEngine::new(&cfg, cfg.geometry.points);
    let e0 = m.elastic_energy().total();
    let mut p_prev = dissipation(&m, &mut engine);
    let (mut dissipated, mut e_prev) = (0.0, e0);
    for _ in 0..(t / dt).round() as usize {
        m.step(dt);
        let p = dissipation(&m, &mut engine);
        assert!(p >= 0.0, "{scheme}: negative power {p}");
        let e = m.elastic_energy().total();
        assert!(e < e_prev, "{scheme}: the energy rose");
        dissipated += 0.5 * (p + p_prev) * dt;
        (p_prev, e_prev) = (p, e);
    }
    assert!(m.kinetic_energy().is_none() && m.fluid().is_none());
    let de = m.elastic_energy().total() - e0;
    (de + dissipated) / de.abs()
}

#[test]
fn the_elastic_energy_falls_at_the_rate_the_loads_work_on_the_periodic_fluid() {
    // As in unbounded creeping flow (tests/suite/stokes.rs): the residual
    // is the scheme's time error plus a floor of the nodal torque's O(ds²);
    // successive halvings' differences fall by 2^order.
    let t = 0.2;
    for (scheme, order) in [
        (Scheme::Euler, 1.0),
        (Scheme::Midpoint, 2.0),
        (Scheme::Trapezoidal, 2.0),
    ] {
        let r: Vec<f64> = [0.004, 0.002, 0.001]
            .iter()
            .map(|&dt| budget_residual(scheme, dt, t))
            .collect();
        eprintln!("{scheme}: budget residual at dt 0.004, 0.002, 0.001: {r:?}");
        let rate = ((r[1] - r[0]) / (r[2] - r[1])).log2();
        assert!(
            (rate - order).abs() < 0.3,
            "{scheme}: order {rate:.2}, not {order}: {r:?}"
        );
        assert!(r[2].abs() < 0.05, "{r:?}");
    }
}

/// The closed ring of `stokes-twisted-ring` in the periodic box of 32³.
fn ring_sets(extra: &[&str]) -> Vec<String> {
    [
        "fluid.model=stokes-periodic",
        "fluid.grid=32",
        "kernel.width=0.3125",
        "rod.points=100",
        "time.step=auto",
    ]
    .iter()
    .chain(extra)
    .map(|s| s.to_string())
    .collect()
}

#[test]
fn a_buckling_ring_in_the_periodic_creeping_flow_keeps_its_linking_number() {
    let sets = ring_sets(&["rod.perturbation=0.05", "rod.ring_seed=0.2"]);
    let r = run_ring("stokes-twisted-ring", &sets, 5.0, 250.0, true).expect("run");
    let lk = r.linking.expect("linking traced");
    eprintln!(
        "Lk(0) {:.5}, max drift {:.3e}, Wr {:?}, Tw {:?}, max out of plane {:.3} cm, {} steps",
        lk.initial,
        lk.max_drift,
        lk.writhe_range,
        lk.twist_range,
        r.max_out_of_plane,
        r.summary.steps
    );
    assert!(lk.max_drift < 0.05, "max |Lk - Lk(0)| = {}", lk.max_drift);
    assert!(r.buckled(), "max out of plane {}", r.max_out_of_plane);
    // Slower than in unbounded flow (the images and the wider kernel of
    // 32³): by 250 s a quarter turn has gone from twist to writhe.
    let dwr = lk.writhe_range.1 - lk.writhe_range.0;
    let dtw = lk.twist_range.1 - lk.twist_range.0;
    assert!(dwr > 0.2 && dtw > 0.2, "Wr range {dwr}, Tw range {dtw}");
}

#[test]
fn michells_threshold_separates_a_stable_ring_from_a_buckling_one_in_the_periodic_box() {
    let tc = michell_threshold(0.3, 0.2);
    let r0 = 2.5;
    let mut verdicts = Vec::new();
    for x in [0.7 * tc, 1.3 * tc] {
        let tau = format!("rod.twist={}", (5.0 - x) / r0);
        let sets = ring_sets(&["rod.ring_seed=1e-3", &tau]);
        let r = run_ring("stokes-twisted-ring", &sets, 5.0, 240.0, false).expect("run");
        eprintln!(
            "x = {x:.3}: growth rate {:.3e} /s, max out of plane {:.2e} cm, {} steps",
            r.growth_rate, r.max_out_of_plane, r.summary.steps
        );
        verdicts.push(r.unstable());
    }
    assert_eq!(verdicts, [false, true], "below and above {tc:.3} turns");
}

#[test]
fn at_mu_100_the_inertial_grid_moves_the_rod_as_the_periodic_creeping_flow() {
    // The plectoneme's rod at μ = 100 on 32³ (Re about 1e-4): the grid
    // fluid, advection off, at a step far beyond the viscous time of a
    // cell (ρ h²/μ = 1e-3 s), so that backward Euler leaves it steady
    // within each step, against the steady solve, both with the `euler`
    // scheme. (Crank-Nicolson, in the other schemes, does not damp the
    // grid's fast modes at such a step: the grid's runs at large μ use
    // `euler`, as validate does.)
    let run = |model: &str| {
        let mut s = Scene::load("plectoneme").expect("preset");
        for kv in [
            "fluid.grid=32",
            "kernel.width=0.3125",
            "fluid.viscosity=100",
            "fluid.advection=off",
            "rod.noise=1e-2",
            "time.step=2",
            "time.scheme=euler",
            &format!("fluid.model={model}"),
        ] {
            s.set(kv).expect("key");
        }
        let scene = s.validate().expect("valid");
        let opts = RunOptions {
            until: Some(400.0),
            ..RunOptions::default()
        };
        run_scene(&scene, &opts, None).expect("run").0
    };
    let (grid, steady) = (run("navier-stokes"), run("stokes-periodic"));
    let (a, b) = (
        grid.energies.elastic.total(),
        steady.energies.elastic.total(),
    );
    let (wa, wb) = (
        grid.diagnostics.writhe.expect("writhe"),
        steady.diagnostics.writhe.expect("writhe"),
    );
    eprintln!(
        "elastic energy at 400 s: grid {a:.6e}, periodic creeping flow {b:.6e}; writhe {} and {}",
        wa, wb
    );
    assert!((a / b - 1.0).abs() < 1e-3, "{a} against {b}");
    assert!((wa - wb).abs() < 1e-3, "{wa} against {wb}");
}

#[test]
fn every_tool_runs_the_periodic_creeping_flow() {
    let dir = common::tempdir();
    let out = dir.path().join("p.mcap");
    let small = [
        "--set",
        "fluid.model=stokes-periodic",
        "--set",
        "fluid.grid=16",
        "--set",
        "kernel.width=0.625",
        "--set",
        "rod.points=24",
    ];
    let mut args = vec![
        "run",
        "plectoneme",
        "--until",
        "4",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(small);
    common::ibrod_ok(dir.path(), &args);
    let rec = ibrod::playback::read_recording(&out).expect("read");
    assert_eq!(rec.facts.fluid_model, FluidModel::StokesPeriodic);
    assert!(rec.scalars.iter().all(|r| r.energies().is_some()));
    let text = ibrod::playback::inspect::inspect(&out, &Default::default()).expect("inspect");
    assert!(
        !text.contains("kinetic"),
        "no fluid inertia, no kinetic energy: {text}"
    );
}
