//! The creeping-flow engine (`fluid.model = "stokes"`, docs/stokes.md) on
//! whole rods:
//! - the energy budget: the elastic energy falls at the rate the mobility
//!   dissipates, dE/dt = −Σ (g·U + m·W) ≤ 0, to the scheme's order;
//! - a straight rod under a uniform force moves with the slender-body
//!   velocity of a cylinder of radius ε/√e;
//! - a buckling closed ring keeps Lk = Tw + Wr, and Michell's threshold
//!   separates a stable ring from one that buckles;
//! - its auto step is stable and not far below the limit;
//! - a run records like any run, without a fluid kinetic energy, and bad
//!   keys get one line.

use crate::common;

use glam::DVec3;
use ibrod::model::{FluidModel, Model, ModelConfig, RodGeometry, Scheme};
use ibrod::playback::read_recording;
use ibrod::record::schema::Quantity;
use ibrod::rod::RodMaterial;
use ibrod::run::{run_scene, RunOptions};
use ibrod::scene::Scene;
use ibrod::stokes::{StokesParams, StokesSolver};
use ibrod::study::ring::{michell_threshold, run_ring};
use std::f64::consts::PI;

/// A twisted open rod of 24 points in creeping flow at μ = 1.
fn config(scheme: Scheme, points: usize) -> ModelConfig {
    ModelConfig {
        material: RodMaterial {
            intrinsic: DVec3::new(0.0, 0.0, 4.0 * PI),
            ..RodMaterial::default()
        },
        geometry: RodGeometry {
            points,
            perturbation: 1e-2,
            noise: 1e-2,
            ..RodGeometry::default()
        },
        fluid: ibrod::fluid::FluidParams {
            viscosity: 1.0,
            ..Default::default()
        },
        scheme,
        fluid_model: FluidModel::Stokes,
        blob: 0.27,
        ..ModelConfig::default()
    }
}

/// `Σ (g·U + m·W)` of the model's current state: the power the rod's loads
/// do on the fluid, summed by a solver of its own.
fn dissipation(m: &Model, solver: &mut StokesSolver) -> f64 {
    let (rod, loads) = (m.rod(), m.loads());
    let n = rod.n_points();
    let (mut u, mut w) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
    solver.velocities(&rod.positions, &loads.force, &loads.torque, &mut u, &mut w);
    loads
        .force
        .iter()
        .zip(&u)
        .chain(loads.torque.iter().zip(&w))
        .map(|(a, b)| a.dot(*b))
        .sum()
}

/// `(ΔE + ∫ P dt) / |ΔE|` over `[0, t]` at step `dt` (P by the trapezoid
/// rule) for a rod of `points` points, checking on the way that P ≥ 0 and
/// that E falls every step.
fn budget_residual(scheme: Scheme, points: usize, dt: f64, t: f64) -> f64 {
    let cfg = config(scheme, points);
    let mut m = Model::new(cfg);
    let mut solver = StokesSolver::new(
        StokesParams {
            viscosity: 1.0,
            blob: 0.27,
        },
        cfg.geometry.points,
    );
    let e0 = m.elastic_energy().total();
    let mut p_prev = dissipation(&m, &mut solver);
    let (mut dissipated, mut e_prev) = (0.0, e0);
    for _ in 0..(t / dt).round() as usize {
        m.step(dt);
        let p = dissipation(&m, &mut solver);
        assert!(p >= 0.0, "{}: negative dissipation {p}", scheme.name());
        let e = m.elastic_energy().total();
        assert!(e < e_prev, "{}: the energy rose", scheme.name());
        dissipated += 0.5 * (p + p_prev) * dt;
        (p_prev, e_prev) = (p, e);
    }
    assert!(m.kinetic_energy().is_none() && m.fluid().is_none());
    let de = m.elastic_energy().total() - e0;
    (de + dissipated) / de.abs()
}

#[test]
fn the_elastic_energy_falls_at_the_rate_the_mobility_dissipates() {
    // The residual has two parts: the scheme's time error, O(dt^order),
    // and a floor that does not depend on dt, because the nodal torque is
    // the rotational gradient of the discrete energy only to leading order
    // (src/rod/loads.rs): O(ds²). The differences of successive halvings
    // remove the floor and fall by 2^order; doubling the points divides the
    // floor by about 4.
    let t = 0.2;
    for (scheme, order) in [
        (Scheme::Euler, 1.0),
        (Scheme::Midpoint, 2.0),
        (Scheme::Trapezoidal, 2.0),
    ] {
        let r: Vec<f64> = [0.004, 0.002, 0.001]
            .iter()
            .map(|&dt| budget_residual(scheme, 24, dt, t))
            .collect();
        eprintln!(
            "{}: budget residual at dt 0.004, 0.002, 0.001: {r:?}",
            scheme.name()
        );
        let rate = ((r[1] - r[0]) / (r[2] - r[1])).log2();
        assert!(
            (rate - order).abs() < 0.3,
            "{}: order {rate:.2}, not {order}: {r:?}",
            scheme.name()
        );
        assert!(r[2].abs() < 0.05, "{r:?}");
    }
    let floor = |points| budget_residual(Scheme::Midpoint, points, 0.001, t);
    let (coarse, fine) = (floor(24), floor(48));
    eprintln!("midpoint, dt 0.001: residual {coarse:.3e} at 24 points, {fine:.3e} at 48");
    let rate = (coarse / fine).log2();
    assert!(rate > 1.7, "the floor falls as ds^{rate:.2}, not ds²");
}

/// Slender-body theory for a cylinder of radius `a` and half-length `l`
/// (Keller & Rubinow 1976) at arclength `s` from its centre, per unit
/// force per length, times `8πμ`: across its axis `ln(4 l1 l2 / a²) + 1`,
/// along it `2 ln(4 l1 l2 / a²) - 2`, with `l1,2 = l ∓ s`.
fn slender_body(l: f64, s: f64, a: f64) -> (f64, f64) {
    let log = (4.0 * (l - s) * (l + s) / (a * a)).ln();
    (log + 1.0, 2.0 * log - 2.0)
}

#[test]
fn a_straight_rod_under_a_uniform_force_moves_with_the_slender_body_velocity() {
    // The regularized line of Stokeslets is the slender body of radius
    // a = ε/√e (both directions; docs/stokes.md). The theory's error is
    // O(ε²/l²) in the middle and grows towards the ends.
    let (length, points, blob, mu) = (6.0, 241, 0.2, 3.0);
    let ds = length / (points - 1) as f64;
    let x: Vec<DVec3> = (0..points)
        .map(|k| DVec3::new(0.0, 0.0, k as f64 * ds - length / 2.0))
        .collect();
    let a = blob / 1f64.exp().sqrt();
    // Each point carries ds of force: the sum is the midpoint rule of the
    // line integral over [-l - ds/2, l + ds/2].
    let l = 0.5 * (length + ds);
    let mut solver = StokesSolver::new(
        StokesParams {
            viscosity: mu,
            blob,
        },
        points,
    );
    let (mut u, mut w) = (vec![DVec3::ZERO; points], vec![DVec3::ZERO; points]);
    let zero = vec![DVec3::ZERO; points];
    let mut means = [0.0; 2];
    for (axis, dir) in [DVec3::X, DVec3::Z].into_iter().enumerate() {
        solver.velocities(&x, &vec![dir * ds; points], &zero, &mut u, &mut w);
        let mut worst: f64 = 0.0;
        for (k, p) in x.iter().enumerate() {
            let theory = [slender_body(l, p.z, a).0, slender_body(l, p.z, a).1][axis];
            let v = u[k].dot(dir) * 8.0 * PI * mu;
            if l - p.z.abs() > 5.0 * blob {
                worst = worst.max((v / theory - 1.0).abs());
            }
            means[axis] += u[k].dot(dir) / points as f64;
        }
        eprintln!("axis {axis}: largest relative difference {worst:.2e} beyond 5ε of the ends");
        assert!(worst < 0.01, "axis {axis}: {worst}");
    }
    // The mean velocity (the sinking speed of the whole rod) against the
    // theory's mean, ⟨ln(4 l1 l2)⟩ = 2 ln(2l) + 2 ln 2 - 2: the ends,
    // where the theory fails, weigh in at O(ε/l).
    let log = 2.0 * (2.0 * l / a).ln() + 2.0 * 2f64.ln() - 2.0;
    let theory = [(log + 1.0), (2.0 * log - 2.0)].map(|t| t / (8.0 * PI * mu));
    for axis in 0..2 {
        let e = means[axis] / theory[axis] - 1.0;
        eprintln!(
            "axis {axis}: mean velocity {:.5e}, theory {:.5e} ({e:+.3})",
            means[axis], theory[axis]
        );
        assert!(e.abs() < 0.03, "axis {axis}: {e}");
    }
}

/// A closed ring in creeping flow, small enough to run in the test suite.
fn ring_sets(extra: &[&str]) -> Vec<String> {
    ["rod.points=100", "time.step=auto"]
        .iter()
        .chain(extra)
        .map(|s| s.to_string())
        .collect()
}

#[test]
fn a_buckling_ring_in_stokes_flow_keeps_its_linking_number() {
    // Michell's mode seeded at 0.2 cm grows by e in about 30 s at μ = 1
    // (p = 5 turns): the ring is well out of its plane by 250 s.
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
    assert!((lk.initial - 4.979).abs() < 0.01, "Lk(0) = {}", lk.initial);
    assert!(lk.max_drift < 0.05, "max |Lk - Lk(0)| = {}", lk.max_drift);
    let dwr = lk.writhe_range.1 - lk.writhe_range.0;
    let dtw = lk.twist_range.1 - lk.twist_range.0;
    assert!(r.buckled(), "max out of plane {}", r.max_out_of_plane);
    assert!(dwr > 0.5 && dtw > 0.5, "Wr range {dwr}, Tw range {dtw}");
}

#[test]
fn michells_threshold_separates_a_stable_ring_from_a_buckling_one_in_stokes_flow() {
    // The probes of the ring study (src/study/ring.rs) on each side of
    // Tw_c = √3 a/a3 = 2.598 turns: p = 5 turns with the excess twist
    // x = p - τ r0 set by τ, the mode seeded.
    let tc = michell_threshold(0.3, 0.2);
    let r0 = 2.5;
    let mut verdicts = Vec::new();
    for x in [0.85 * tc, 1.15 * tc] {
        let tau = format!("rod.twist={}", (5.0 - x) / r0);
        let sets = ring_sets(&["rod.ring_seed=1e-3", &tau]);
        let r = run_ring("stokes-twisted-ring", &sets, 5.0, 120.0, false).expect("run");
        eprintln!(
            "x = {x:.3}: growth rate {:.3e} /s, max out of plane {:.2e} cm, {} steps",
            r.growth_rate, r.max_out_of_plane, r.summary.steps
        );
        verdicts.push(r.unstable());
    }
    assert_eq!(verdicts, [false, true], "below and above {tc:.3} turns");
}

#[test]
fn the_auto_step_is_stable_and_within_three_times_the_limit() {
    use ibrod::study::stability::{is_stable, StabilityCase};
    let case = StabilityCase {
        modulus: 54.0,
        viscosity: 1.0,
        grid: 32,
        kernel_cells: 1,
        scheme: Scheme::Midpoint,
        fluid_model: FluidModel::Stokes,
        ring: false,
    };
    let scene = ibrod::study::stability::case_scene(&case, 1.0).expect("scene");
    let estimate = ibrod::time_step::stable_time_step(&scene.model);
    assert!(is_stable(&case, estimate, 300).expect("probe"));
    assert!(!is_stable(&case, 3.0 * estimate, 300).expect("probe"));
    // Stokes flow has no other time scale: the limit is proportional to μ.
    let slower = StabilityCase {
        viscosity: 10.0,
        ..case
    };
    let ten = ibrod::study::stability::case_scene(&slower, 1.0).expect("scene");
    let ratio = ibrod::time_step::stable_time_step(&ten.model) / estimate;
    assert!((ratio - 10.0).abs() < 1e-9, "{ratio}");
}

#[test]
fn a_stokes_run_records_both_formats_without_a_kinetic_energy() {
    let dir = common::tempdir();
    let (rrd, mcap) = (dir.path().join("s.rrd"), dir.path().join("s.mcap"));
    let mut scene = Scene::load("stokes-plectoneme").expect("preset");
    scene.set("rod.points=40").expect("set");
    scene.set("record.every=5").expect("set");
    let scene = scene.validate().expect("valid");
    assert_eq!(scene.model.fluid_model.name(), "stokes");
    let opts = RunOptions {
        steps: Some(20),
        outputs: vec![rrd.clone(), mcap.clone()],
        ..Default::default()
    };
    let (summary, _) = run_scene(&scene, &opts, None).expect("run");
    assert_eq!(summary.energies.kinetic, None);
    assert_eq!(summary.energies.total(), summary.energies.elastic.total());
    for path in [&rrd, &mcap] {
        let rec = read_recording(path).expect("read");
        assert_eq!(rec.facts.fluid_model, FluidModel::Stokes);
        assert!(rec.facts_complete);
        assert_eq!(rec.geometry.len(), 5, "steps 0, 5, 10, 15, 20");
        assert_eq!(rec.scalars.len(), 21);
        for r in &rec.scalars {
            assert_eq!(r.get(Quantity::EnergyKinetic), None, "{}", path.display());
            let (total, elastic) = (
                r.get(Quantity::EnergyTotal).expect("total"),
                r.get(Quantity::EnergyElastic).expect("elastic"),
            );
            assert_eq!(total, elastic);
            assert!(r.energies().is_some());
        }
        let text = ibrod::playback::inspect::inspect(path, &Default::default()).expect("inspect");
        assert!(!text.contains("kinetic"), "{text}");
    }
}

#[test]
fn bad_stokes_keys_get_one_line_and_exit_2() {
    let dir = common::tempdir();
    for (args, want) in [
        (
            vec!["run", "loop", "--set", "fluid.model=darcy"],
            vec!["fluid.model", "darcy", "stokes"],
        ),
        (
            vec![
                "run",
                "loop",
                "--set",
                "fluid.model=stokes",
                "--set",
                "stokes.blob=-1",
            ],
            vec!["stokes.blob", "-1", "positive"],
        ),
        (
            // The blob is checked under every engine.
            vec!["run", "loop", "--set", "stokes.blob=0"],
            vec!["stokes.blob", "0", "positive"],
        ),
        (
            vec!["converge", "stokes-plectoneme", "--grids", "32,64"],
            vec!["--grids", "no fluid velocity", "--blobs"],
        ),
        (
            // Half the point spacing (6 cm / 119): the automatic step
            // does not hold there (the guard stops such a run at step 13).
            vec!["run", "stokes-plectoneme", "--set", "stokes.blob=0.025"],
            vec![
                "stokes.blob",
                "0.025",
                "point spacing (0.0504 cm)",
                "0.0378",
            ],
        ),
    ] {
        let out = common::ibrod(dir.path(), &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        for w in want {
            assert!(err.contains(w), "{args:?}: `{w}` not in {err}");
        }
    }
}
