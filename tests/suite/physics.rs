//! Physical behaviour of the coupled solver on small grids.
//! Each test pins one behaviour so that an optimisation cannot silently change it.

use glam::DVec3;
use ibrod::grid::Grid;
use ibrod::model::{Model, ModelConfig, RodGeometry, Scheme};
use ibrod::record::memory::MemoryRecorder;
use ibrod::record::schema::{Quantity, ScalarRow};
use ibrod::record::Energies;
use ibrod::record::{Recorder, RunFacts, Streams};
use ibrod::rod::RodMaterial;
use ibrod::simulation::{RunSummary, Simulation, StopCriteria};
use ibrod::time_step::TimeStep;
use std::f64::consts::PI;

/// The energies of a row the memory recorder kept (all streams are on).
fn energies(r: &ScalarRow) -> Energies {
    r.energies().expect("energies recorded")
}

fn config32(curvature: f64, twist: f64) -> ModelConfig {
    ModelConfig {
        grid: Grid::new(32, 10.0),
        kernel_cells: 1,
        material: RodMaterial {
            intrinsic: DVec3::new(curvature, 0.0, twist),
            ..RodMaterial::default()
        },
        scheme: ibrod::model::Scheme::Euler,
        ..ModelConfig::default()
    }
}

fn info(config: &ModelConfig) -> RunFacts {
    RunFacts {
        scene_name: "test".into(),
        description: String::new(),
        scene_toml: String::new(),
        started_from: String::new(),
        grid_n: config.grid.n,
        box_side: config.grid.side,
        kernel_width: config.kernel_cells as f64 * config.grid.h,
        spacing: config.geometry.spacing(),
        scheme: config.scheme.name().to_string(),
        fluid_model: config.fluid_model,
        n_points: config.geometry.points,
        closed: config.geometry.closed,
        ribbon_width: 0.1,
        triad_length: 0.1,
        streams: Streams::default(),
        every: 10,
        version: String::new(),
    }
}

fn run(config: ModelConfig, dt: f64, end: f64) -> (RunSummary, MemoryRecorder, Simulation) {
    let mut sim = Simulation::new(
        Model::new(config),
        TimeStep::Fixed(dt),
        StopCriteria {
            end_time: end,
            max_steps: None,
            wall_time: None,
        },
    );
    sim.schedules.record.drawing = ibrod::simulation::Schedule::Steps(50);
    sim.schedules.record.state = ibrod::simulation::Schedule::Steps(50);
    sim.streams.topology = false;
    let mut mem = MemoryRecorder::default();
    let summary = {
        let mut recs: [&mut dyn Recorder; 1] = [&mut mem];
        sim.run(&info(&config), &mut recs, None)
            .expect("run succeeds")
    };
    (summary, mem, sim)
}

#[test]
fn helix_relaxes_to_the_kirchhoff_radius_and_pitch() {
    let (kappa, tau) = (1.5, PI);
    let (summary, _, _) = run(config32(kappa, tau), 0.02, 20.0);
    let fit = summary
        .helix
        .unwrap_or_else(|| panic!("no helix fit; shape {}", summary.shape));
    let r = kappa / (kappa * kappa + tau * tau);
    let p = tau / (kappa * kappa + tau * tau);
    assert!(
        (fit.radius / r - 1.0).abs() < 0.05,
        "radius {} vs {r}",
        fit.radius
    );
    assert!(
        (fit.rise_per_radian.abs() / p - 1.0).abs() < 0.05,
        "pitch {} vs {p}",
        fit.rise_per_radian
    );
}

#[test]
fn curvature_without_twist_curls_towards_a_ring() {
    let kappa = 1.0;
    let (summary, _, _) = run(config32(kappa, 0.0), 0.02, 20.0);
    let fit = summary
        .helix
        .unwrap_or_else(|| panic!("no fit; shape {}", summary.shape));
    assert!(fit.radius < 1.15 / kappa, "radius {}", fit.radius);
}

#[test]
fn a_stress_free_rod_stays_straight() {
    // At μ = 0.01 the perturbation's energy sloshes between rod and fluid and
    // decays by about 10× per 10 s; R1's 1e-6 needs ~60 s (validate --full).
    let (summary, mem, _) = run(config32(0.0, 0.0), 0.02, 20.0);
    assert_eq!(summary.shape.name(), "straight");
    let worst = mem
        .scalars
        .iter()
        .map(|r| {
            r.get(Quantity::MaxCurvature)
                .expect("max curvature recorded")
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-3, "max curvature over the run {worst}");
    let e0 = energies(&mem.scalars[0]).total();
    let e1 = summary.energies.total();
    assert!(e1 < 2e-2 * e0, "energy {e0} -> {e1}");
}

#[test]
fn momentum_stays_zero_and_triads_orthonormal_over_a_long_run() {
    let config = ModelConfig {
        grid: Grid::new(16, 10.0),
        kernel_cells: 1,
        geometry: RodGeometry {
            length: 6.0,
            points: 40,
            perturbation: 1e-2,
            offset: glam::DVec3::ZERO,
            ..RodGeometry::default()
        },
        material: RodMaterial {
            intrinsic: DVec3::new(1.0, 0.5, 3.0 * PI),
            ..RodMaterial::default()
        },
        scheme: ibrod::model::Scheme::Euler,
        ..ModelConfig::default()
    };
    let mut model = Model::new(config);
    let mut worst_momentum: f64 = 0.0;
    for _ in 0..1000 {
        model.step(0.01);
        let u = model.fluid().expect("grid").velocity();
        let scale = u.max_norm().max(1e-300) * config.grid.cell_count() as f64;
        for s in u.sums() {
            worst_momentum = worst_momentum.max(s.abs() / scale);
        }
    }
    assert!(
        model.fluid().expect("grid").velocity().max_norm() > 1e-6,
        "the rod must have moved the fluid"
    );
    assert!(
        worst_momentum < 1e-12,
        "relative mean momentum {worst_momentum}"
    );
    let err = model.rod().orthonormality_error();
    assert!(err < 1e-12, "orthonormality error {err}");
}

#[test]
fn the_same_scene_twice_is_bit_identical() {
    let config = ModelConfig {
        geometry: RodGeometry {
            points: 60,
            ..RodGeometry::default()
        },
        ..config32(0.0, 4.0 * PI)
    };
    let a = run(config, 0.02, 1.0).2;
    let b = run(config, 0.02, 1.0).2;
    assert_eq!(a.model.rod(), b.model.rod());
    assert_eq!(
        a.model.fluid().expect("grid").velocity(),
        b.model.fluid().expect("grid").velocity()
    );
}

#[test]
fn energy_is_dissipated_by_a_relaxing_rod() {
    // A passive rod in a viscous fluid: elastic + kinetic energy does not grow.
    let config = ModelConfig {
        geometry: RodGeometry {
            points: 60,
            ..RodGeometry::default()
        },
        ..config32(1.5, PI)
    };
    let (_, mem, _) = run(config, 0.02, 3.0);
    let totals: Vec<f64> = mem.scalars.iter().map(|r| energies(r).total()).collect();
    for w in totals.windows(2) {
        assert!(
            w[1] <= w[0] * (1.0 + 1e-9) + 1e-12,
            "energy rose {} -> {}",
            w[0],
            w[1]
        );
    }
}

#[test]
fn the_size_of_the_seed_decides_whether_the_twisted_rod_loops() {
    // κ = 0, τ = 4π, μ = 0.01 at 32³ (c = h, 60 points) to 20 s. Buckling is
    // a race between the twist spinning out through the free ends and the
    // growth of the buckle from the initial perturbation ε: from ε = 1e-4
    // the buckle stays weak and unwinds; from ε = 1e-2 it closes into one
    // loop whose contact site lies near the middle (docs/validation.md, "The seed").
    let loop_at = |eps: f64| {
        let config = ModelConfig {
            geometry: RodGeometry {
                points: 60,
                perturbation: eps,
                ..RodGeometry::default()
            },
            ..config32(0.0, 4.0 * PI)
        };
        run(config, 0.01, 20.0).0
    };
    let weak = loop_at(1e-4);
    assert!(weak.contacts.is_empty(), "ε = 1e-4: {:?}", weak.contacts);
    let seeded = loop_at(1e-2);
    assert_eq!(seeded.contacts.len(), 1, "ε = 1e-2: {:?}", seeded.contacts);
    let c = &seeded.contacts[0];
    let centre = 0.5 * (c.first + c.second) as f64 / 59.0;
    assert!((centre - 0.5).abs() < 1.0 / 6.0, "contact at {c:?}");
}

/// Final positions after `end` s with step `dt`.
fn final_positions(config: ModelConfig, dt: f64, end: f64) -> Vec<DVec3> {
    let mut model = Model::new(config);
    let steps = (end / dt).round() as usize;
    for _ in 0..steps {
        model.step(dt);
    }
    model.rod().positions.clone()
}

fn max_distance(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.distance(*y))
        .fold(0.0, f64::max)
}

/// Self-convergence in time on a fixed grid: the differences between
/// solutions at dt, dt/2, dt/4 shrink by 2 per halving for `euler` and by 4
/// for `midpoint` and `trapezoidal`, which also have the smaller errors.
#[test]
fn euler_is_first_order_in_time_and_midpoint_and_trapezoidal_second() {
    let mut errors = Vec::new();
    for scheme in Scheme::ALL {
        let config = ModelConfig {
            scheme,
            geometry: RodGeometry {
                perturbation: 1e-2,
                ..RodGeometry::default()
            },
            ..config32(1.0, 2.0 * PI)
        };
        let end = 0.4;
        let x: Vec<Vec<DVec3>> = [0.02, 0.01, 0.005]
            .iter()
            .map(|&dt| final_positions(config, dt, end))
            .collect();
        let (d1, d2) = (max_distance(&x[0], &x[1]), max_distance(&x[1], &x[2]));
        let ratio = d1 / d2;
        eprintln!("{scheme:?}: |X(dt)-X(dt/2)| = {d1:.3e}, |X(dt/2)-X(dt/4)| = {d2:.3e}, ratio {ratio:.2}");
        errors.push(d2);
        match scheme {
            Scheme::Euler => assert!((1.6..2.6).contains(&ratio), "euler ratio {ratio}"),
            Scheme::Midpoint | Scheme::Trapezoidal => {
                assert!((3.2..5.0).contains(&ratio), "{scheme:?} ratio {ratio}")
            }
        }
    }
    for (k, scheme) in [(1, "midpoint"), (2, "trapezoidal")] {
        assert!(
            errors[k] < errors[0],
            "{scheme} error {:.3e} vs euler {:.3e}",
            errors[k],
            errors[0]
        );
    }
}

/// The seeded loop (κ = 0, τ = 4π, ε = 1e-2) at Table I's 64³ through its
/// buckling (to 3 s): the first-order scheme
/// lets the elastic energy rise in single steps while the fluid returns
/// energy at Re ~ 1e3 (paper Fig. 3 has it monotone); the midpoint scheme's
/// elastic energy falls in every step, and both close the same loop.
#[test]
fn midpoint_keeps_the_elastic_energy_of_the_loop_falling() {
    let rises = |scheme: Scheme| {
        let config = ModelConfig {
            scheme,
            geometry: RodGeometry {
                perturbation: 1e-2,
                ..RodGeometry::default()
            },
            material: RodMaterial {
                intrinsic: DVec3::new(0.0, 0.0, 4.0 * PI),
                ..RodMaterial::default()
            },
            ..ModelConfig::default()
        };
        let (summary, mem, _) = run(config, 0.01, 3.0);
        let e: Vec<f64> = mem
            .scalars
            .iter()
            .map(|r| energies(r).elastic.total())
            .collect();
        let up: Vec<f64> = e
            .windows(2)
            .map(|w| (w[1] - w[0]) / e[0])
            .filter(|d| *d > 0.0)
            .collect();
        let worst = up.iter().copied().fold(0.0, f64::max);
        eprintln!(
            "{scheme:?}: elastic energy rose in {} of {} steps, largest rise {worst:.2e} of E(0); contacts {:?}",
            up.len(),
            e.len() - 1,
            summary.contacts
        );
        (worst, summary)
    };
    // Euler's one-step rises (its first-order error in the transient) are
    // printed, not pinned: a better euler must not fail this test.
    let (_, euler) = rises(Scheme::Euler);
    let (midpoint_worst, midpoint) = rises(Scheme::Midpoint);
    assert_eq!(euler.contacts.len(), 1, "euler: {:?}", euler.contacts);
    assert_eq!(
        midpoint.contacts.len(),
        1,
        "midpoint: {:?}",
        midpoint.contacts
    );
    // Tolerance: a rise of 1e-9 of E(0) (0.1 µg cm²/s²) is round-off in the
    // 95 g cm²/s² of twist; euler's rises are 1e-4..3e-3 of E(0).
    assert!(
        midpoint_worst < 1e-9,
        "midpoint: the elastic energy rose by {midpoint_worst:.2e} of E(0) in one step"
    );
}
