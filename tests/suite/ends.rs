//! Rods held, pulled and turned at their ends (docs/ends.md), on whole rods:
//! - a clamped end stays put, to the tether's tolerance, while the rest of
//!   the rod moves, in every engine and scheme;
//! - a held straight rod pulled by a force T at its other end stretches by
//!   exactly T L / b3 and the support pulls back with -T;
//! - with free ends the elastic energy falls at the rate the fluid
//!   dissipates; with held, driven and loaded ends the budget
//!   Δ(E + V) = W - ∫ dissipation closes to the scheme's order;
//! - clamped at both ends, Lk = Tw + Wr of the rod closed far along its
//!   axis grows by the turns the driven end imposes, and stays put once
//!   they stop, while the rod buckles and writhes;
//! - a bad end key gets one line and exit code 2.

use crate::common;

use glam::DVec3;
use ibrod::diagnostics::ends::{closed_writhe, ribbon_twist};
use ibrod::model::{FluidModel, Model, ModelConfig, RodGeometry, Scheme};
use ibrod::rod::ends::{EndCondition, EndKind, Ends};
use ibrod::rod::RodMaterial;
use std::f64::consts::TAU;

fn end(kind: EndKind) -> EndCondition {
    EndCondition {
        kind,
        ..EndCondition::default()
    }
}

/// A straight open rod of `points` points and length `length` in creeping
/// flow at μ = 1 (unbounded, blob 0.27 cm).
fn creeping(length: f64, points: usize, scheme: Scheme, ends: Ends) -> ModelConfig {
    ModelConfig {
        geometry: RodGeometry {
            length,
            points,
            perturbation: 0.0,
            ..RodGeometry::default()
        },
        fluid: ibrod::fluid::FluidParams {
            viscosity: 1.0,
            ..Default::default()
        },
        scheme,
        fluid_model: FluidModel::Stokes,
        blob: 0.27,
        ends,
        ..ModelConfig::default()
    }
}

fn max_rotation(a: &glam::DMat3, b: &glam::DMat3) -> f64 {
    let q = glam::DQuat::from_mat3(&(*a * b.transpose()));
    q.to_scaled_axis().length()
}

/// A rod with intrinsic curvature clamped at its start curls up in every
/// engine and scheme, while the clamped point and triad stay within the
/// tethers' stated tolerance (docs/ends.md): the default stiffnesses hold
/// the end as a segment holds its neighbour, so the point gives way by at
/// most the rod's largest transmitted force times `ds / b` and the triad
/// turns by at most its largest transmitted moment times `ds / a` (the
/// rod's largest strain over one spacing; a margin of 1.5 for the motion).
#[test]
fn a_clamped_end_stays_put_while_the_rest_moves() {
    let mut results: Vec<(String, f64, f64, f64, f64)> = Vec::new();
    for fluid_model in FluidModel::ALL {
        for scheme in Scheme::ALL {
            let config = ModelConfig {
                grid: ibrod::grid::Grid::new(16, 8.0),
                material: RodMaterial {
                    intrinsic: DVec3::new(0.8, 0.0, 0.0),
                    ..RodMaterial::default()
                },
                geometry: RodGeometry {
                    length: 4.0,
                    points: 24,
                    perturbation: 0.0,
                    ..RodGeometry::default()
                },
                fluid: ibrod::fluid::FluidParams {
                    viscosity: match fluid_model {
                        FluidModel::NavierStokes => 0.01,
                        FluidModel::Stokes => 1.0,
                        // The kernel's fat rod on 16³ drags more.
                        FluidModel::StokesPeriodic => 0.1,
                    },
                    ..Default::default()
                },
                scheme,
                fluid_model,
                blob: 0.27,
                ends: Ends {
                    start: end(EndKind::Clamped),
                    ..Ends::default()
                },
                ..ModelConfig::default()
            };
            let mut model = Model::new(config);
            let start = model.rod().clone();
            let dt = if fluid_model.has_inertia() {
                0.01
            } else {
                5e-3
            };
            for _ in 0..400 {
                model.step(dt);
            }
            let what = format!("{scheme} with {fluid_model}");
            assert!(model.is_finite(), "{what}");
            let rod = model.rod();
            let m = rod.n_points();
            let moved = (1..m)
                .map(|k| (rod.positions[k] - start.positions[k]).length())
                .fold(0.0, f64::max);
            let held = (rod.positions[0] - start.positions[0]).length();
            let turned = max_rotation(&rod.triads[m - 1], &start.triads[m - 1]);
            let clamp = max_rotation(&rod.triads[0], &start.triads[0]);
            eprintln!(
                "{what}: the rest moved {moved:.3e} cm, the clamped point {held:.3e} cm; the free end turned {turned:.3e} rad, the clamped triad {clamp:.3e} rad"
            );
            let loads = model.loads();
            let (b, a) = (
                config.material.force_moduli().max_element(),
                config.material.moment_moduli().max_element(),
            );
            let max_len = |v: &[DVec3]| v.iter().map(|x| x.length()).fold(0.0, f64::max);
            let held_tol = max_len(&loads.segment_force) * rod.spacing / b;
            let clamp_tol = max_len(&loads.segment_moment) * rod.spacing / a;
            eprintln!("{what}: tolerances {held_tol:.3e} cm, {clamp_tol:.3e} rad");
            results.push((what, moved, held / held_tol, turned, clamp / clamp_tol));
        }
    }
    for (what, moved, held, turned, clamp) in results {
        assert!(moved > 0.1, "{what}: the rod hardly moved ({moved:e} cm)");
        assert!(
            turned > 0.1,
            "{what}: the free end hardly turned ({turned:e} rad)"
        );
        assert!(
            held < 1.5,
            "{what}: the clamped point moved {held} tolerances"
        );
        assert!(
            clamp < 1.5,
            "{what}: the clamped triad turned {clamp} tolerances"
        );
    }
}

/// Held at its start and pulled along its axis by T at its end, a straight
/// rod at rest stretches by `T L / b3` (every segment carries the tension
/// T, so `D3·X' = 1 + T/b3`), and the support's force is `-T`.
#[test]
fn a_held_rod_under_tension_stretches_by_t_over_b() {
    let (length, tension) = (3.0, 2.0);
    let ends = Ends {
        start: end(EndKind::Held),
        end: EndCondition {
            force: DVec3::new(0.0, 0.0, tension),
            ..end(EndKind::Free)
        },
        ..Ends::default()
    };
    let config = creeping(length, 30, Scheme::Euler, ends);
    let b = config.material.stretch_modulus;
    let mut model = Model::new(config);
    assert_eq!(model.end_tethers().axis(), DVec3::Z);
    for _ in 0..4000 {
        model.step(5e-3);
    }
    let tethers = model.end_tethers();
    let stretch = tethers.extension(model.rod()) - length;
    let want = tension * length / b;
    let loads = model.end_loads().expect("held");
    eprintln!(
        "stretch {stretch:.9e} cm, T L / b = {want:.9e} cm; support force {}",
        loads.start.total_force()
    );
    assert!(
        (stretch - want).abs() < 1e-6 * want,
        "stretch {stretch:e} vs T L / b = {want:e}"
    );
    assert!((loads.start.total_force() + DVec3::new(0.0, 0.0, tension)).length() < 1e-6 * tension);
    // The held point moved by the support's force over the tether's
    // stiffness, b / ds by default: T ds / b.
    let ds = model.rod().spacing;
    let held = (model.rod().positions[0].z - (-0.5 * length + 5.0)).abs();
    assert!((held - tension * ds / b).abs() < 1e-6 * held, "{held:e}");
}

/// `E_elastic + V - W` and `∫ Σ (g·U + m·W) dt` over `steps` steps of the
/// euler scheme in creeping flow (the loads and velocities of each step's
/// start, the step's own): their sum is the budget's residual; and `W`.
fn budget(config: ModelConfig, dt: f64, steps: usize) -> (f64, f64, f64) {
    let mut model = Model::new(config);
    let energy = |m: &Model| {
        m.elastic_energy().total() + m.end_loads().map_or(0.0, |l| l.tether_energy) - m.end_work()
    };
    let e0 = energy(&model);
    let mut dissipated = 0.0;
    for _ in 0..steps {
        let loads = model.loads().clone();
        model.step(dt);
        let power: f64 = loads
            .force
            .iter()
            .zip(model.point_velocities())
            .map(|(g, u)| g.dot(*u))
            .sum::<f64>()
            + loads
                .torque
                .iter()
                .zip(model.point_spins())
                .map(|(m, w)| m.dot(*w))
                .sum::<f64>();
        dissipated += power * dt;
    }
    (energy(&model) - e0, dissipated, model.end_work())
}

/// Free ends: the elastic energy of a twisted rod falls, at the rate the
/// fluid dissipates. Held, driven and loaded ends: `E + V - W` falls at
/// that rate, the work of the loads and of the moving tethers included.
/// Both budgets close to first order in the step (euler).
#[test]
fn free_energy_decays_and_a_loaded_budget_balances_the_work_of_the_loads() {
    let loaded = Ends {
        start: end(EndKind::Clamped),
        end: EndCondition {
            kind: EndKind::Driven,
            speed: DVec3::new(0.4, 0.0, 1.0),
            turns: 0.5,
            turn_time: 0.4,
            force: DVec3::new(0.3, 0.0, 1.0),
            torque: DVec3::new(0.0, 0.0, 0.2),
            ramp: 0.2,
        },
        body_force: DVec3::new(0.0, -0.2, 0.0),
        ..Ends::default()
    };
    for (what, ends) in [("free", Ends::default()), ("loaded", loaded)] {
        let mut config = creeping(3.0, 24, Scheme::Euler, ends);
        config.material.intrinsic = DVec3::new(0.5, 0.0, TAU);
        config.geometry.perturbation = 1e-2;
        let residuals: Vec<f64> = [4e-3, 2e-3, 1e-3]
            .iter()
            .map(|&dt| {
                let (de, dissipated, work) = budget(config, dt, (0.5 / dt) as usize);
                if what == "loaded" {
                    assert!(
                        work.abs() > 0.2 * dissipated.abs(),
                        "the loads work: {work:e}"
                    );
                }
                if what == "free" {
                    assert!(de < 0.0, "the free rod's energy must fall: {de:e}");
                }
                eprintln!("{what}, dt {dt}: Δ(E + V - W) {de:.6e}, dissipated {dissipated:.6e}");
                (de + dissipated) / dissipated.abs()
            })
            .collect();
        eprintln!("{what}: relative residuals {residuals:?}");
        // The residual is `r0 + C dt`: the rod's own torques are the
        // energy's gradient to leading order only (tests/suite/loads.rs),
        // which leaves an offset r0 that does not move with the step; the
        // differences of successive residuals halve with the step.
        assert!(
            residuals.iter().all(|r| r.abs() < 0.01),
            "{what}: {residuals:?}"
        );
        let ratio = (residuals[0] - residuals[1]) / (residuals[1] - residuals[2]);
        eprintln!("{what}: ratio of successive differences {ratio:.3}");
        assert!(
            (1.6..2.6).contains(&ratio),
            "{what}: not first order, {residuals:?}"
        );
    }
}

/// Lk = Tw + Wr of the rod closed far along its axis, and the turns its
/// end triads actually made (imposed, plus the lag of each clamped triad
/// behind its target, `θ = -N / k_r`, along the axis).
fn linking_and_turns(model: &Model) -> (f64, f64, f64) {
    let t = model.end_tethers();
    let e = t.axis();
    let tw = ribbon_twist(model.rod());
    let wr = closed_writhe(model.rod(), e);
    let loads = model.end_loads().expect("clamped");
    let (_, kr) = t.stiffnesses();
    let lag = |n: DVec3, sign: f64| -(n.dot(sign * e)) / kr / TAU;
    let turns = t.imposed_turns(model.time())
        + lag(loads.start.tether_torque, -1.0)
        + lag(loads.end.tether_torque, 1.0);
    (tw + wr, turns, wr)
}

/// Clamped at its start and driven (turned, not moved) at its end, a
/// straight rod given five turns over 40 s buckles (beyond Greenhill's
/// twisting moment for clamped ends, 8.99 a/L, once the twist has spread);
/// Lk grows by the turns the triads make, and once they stop it stays put
/// while the shape goes on changing.
#[test]
fn lk_grows_by_the_imposed_turns_and_is_conserved_without_them() {
    let ends = Ends {
        start: end(EndKind::Clamped),
        end: EndCondition {
            turns: 5.0,
            turn_time: 40.0,
            ..end(EndKind::Driven)
        },
        ..Ends::default()
    };
    let mut config = creeping(3.0, 40, Scheme::Euler, ends);
    config.geometry.noise = 1e-3;
    let mut model = Model::new(config);
    let (lk0, turns0, _) = linking_and_turns(&model);
    assert!(lk0.abs() < 0.01 && turns0.abs() < 1e-3, "{lk0} {turns0}");
    let dt = 5e-3;
    let mut worst: f64 = 0.0;
    let mut at_stop = (0.0, 0.0);
    for step in 1..=16000 {
        model.step(dt);
        if step % 1000 == 0 {
            let (lk, turns, wr) = linking_and_turns(&model);
            let (lk, turns) = (lk - lk0, turns - turns0);
            eprintln!(
                "t = {:.1} s: Lk {lk:.6}, turns made {turns:.6}, imposed {:.4}, Wr {wr:.4}",
                model.time(),
                model.end_tethers().imposed_turns(model.time())
            );
            worst = worst.max((lk - turns).abs());
            if step == 9000 {
                at_stop = (lk, wr);
            }
        }
    }
    let (lk, turns, wr) = linking_and_turns(&model);
    let (lk, turns) = (lk - lk0, turns - turns0);
    assert!(model.is_finite());
    // To 0.3 % of the five turns: the discrete Tw + Wr of a bent and
    // twisted polygon, and the clamps' tangents tilting by their lag.
    assert!(worst < 0.015, "Lk differs from the turns made by {worst:e}");
    assert!((turns - 5.0).abs() < 0.3, "turns made {turns}");
    // After the turns stop (t = 40 s) and the clamps have caught up with
    // their targets (45 s), Lk stays while the writhe moves.
    assert!(
        (lk - at_stop.0).abs() < 3e-3,
        "Lk {lk} vs {} at 45 s",
        at_stop.0
    );
    assert!(wr.abs() > 0.05, "the rod buckled: Wr = {wr}");
    assert!(
        (wr - at_stop.1).abs() > 2e-3,
        "the shape went on changing: Wr {wr} vs {}",
        at_stop.1
    );
}

/// A bad end key: one line naming the key, the value and what is allowed,
/// exit code 2.
#[test]
fn bad_end_keys_get_one_line() {
    let dir = common::tempdir();
    for (set, key) in [
        ("ends.start.kind=glued", "ends.start.kind"),
        ("ends.stiffness=-1", "ends.stiffness"),
        ("ends.end.turn_time=-2", "ends.end.turn_time"),
        ("ends.end.speed=[0, 0, 1]", "ends.end.speed"),
        ("ends.start.turns=2", "ends.start.turns"),
        ("ends.contact_diameter=-0.1", "ends.contact_diameter"),
        ("ends.contact_stiffness=0", "ends.contact_stiffness"),
        ("ends.end.kind=pushed", "ends.end.kind"),
    ] {
        let out = common::ibrod(
            dir.path(),
            &["run", "straight", "--steps", "1", "--set", set],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{set}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{set}: {err}");
        assert!(err.contains(key), "{set}: {err}");
    }
    // On a closed rod an end kind, and the strands' repulsion, are refused,
    // not ignored.
    for (set, key) in [
        ("ends.start.kind=clamped", "ends.start.kind"),
        ("ends.contact_diameter=0.1", "ends.contact_diameter"),
    ] {
        let out = common::ibrod(
            dir.path(),
            &["run", "twisted-ring", "--steps", "1", "--set", set],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{set}: {err}");
        assert!(
            err.contains(key) && err.contains("open rod"),
            "{set}: {err}"
        );
    }
}

/// A turned rod gains energy from its turns: eight turns in 20 s take a
/// short tweezers' rod from 0.03 to about 43 g cm²/s² of elastic energy,
/// past a thousand times its start. The instability guard watches the
/// energy less the loads' work, so the run completes (the total energy
/// alone tripped the guard at 11.9 s).
#[test]
fn the_guard_lets_the_loads_work_raise_the_energy() {
    let dir = common::tempdir();
    let out = dir.path().join("turned.mcap");
    let output = common::ibrod(
        dir.path(),
        &[
            "run",
            "tweezers",
            "--set",
            "rod.length=3.0",
            "--set",
            "rod.points=40",
            "--set",
            "ends.end.force=[0.0, 0.0, 0.5]",
            "--set",
            "ends.end.turns=8",
            "--set",
            "ends.end.turn_time=20.0",
            "--set",
            "time.end=25.0",
            "--set",
            "ends.contact_diameter=0.1",
            "--out",
            out.to_str().expect("utf-8 path"),
        ],
    );
    let text = String::from_utf8_lossy(&output.stdout);
    let err = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(0), "{err}");
    // The run reaches its end (a varying step ends it within half a step).
    let reached: f64 = text
        .split("steps to t = ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no end time in {text}"));
    assert!((reached - 25.0).abs() < 0.01, "{text}");
}

/// Greenhill's criterion for a rod clamped at one end, its other triad
/// held and that end point pulled along the axis by a tension `T`: the
/// linearized problem for the tangent's tilt `v = w'` (with `w` the
/// complex lateral displacement) is `A v'' - i M v' - T v = 0` with
/// `v(0) = v(L) = 0`, the hinged rod's, so the straight rod buckles when
/// `(M / 2A)² = T / A + (π / L)²`. With the triads untwisted against an
/// intrinsic twist `τ` the clamps hold `M = a3 τ`:
/// `τc = 2 √(A T + π² A² / L²) / a3`. Returned in units of π /cm.
fn greenhill_tau_c(bend: f64, twist: f64, tension: f64, length: f64) -> f64 {
    use std::f64::consts::PI;
    let a = bend;
    2.0 * (a * tension + PI * PI * a * a / (length * length)).sqrt() / twist / PI
}

/// The `greenhill` preset (A = 0.3, a3 = 0.2, L = 3 cm, T = 0.5 dyn, in
/// creeping flow at μ = 1): `ibrod critical-twist`'s bisection on τ, in its
/// departure reading (for a rod whose ends hold their triads: "the final
/// shape is not straight"), brackets Greenhill's τc = 1.5875π in a bracket
/// 0.0625π wide. (Measured at a bracket 0.012π wide: 1.598π..1.609π, 1 %
/// above; the clamps give way by 0.3 % of the twist, and just above τc the
/// buckle grows too slowly to show in a 1000 s probe.)
#[test]
fn greenhill_criterion_is_bracketed_by_a_bisection_in_creeping_flow() {
    use ibrod::study::critical::{critical_twist, CriticalOptions};
    let scene = ibrod::scene::Scene::load("greenhill")
        .expect("preset")
        .validate()
        .expect("valid");
    let mat = scene.model.material;
    let tension = scene.model.ends.end.force.z;
    let want = greenhill_tau_c(
        mat.bending_modulus[0],
        mat.twist_modulus,
        tension,
        scene.model.geometry.length,
    );
    assert!((want - 1.5875).abs() < 1e-3, "{want}");
    let o = CriticalOptions {
        scene: "greenhill".into(),
        viscosity: 1.0,
        lo: 1.0,
        hi: 2.0,
        tol: 0.1,
        ..CriticalOptions::default()
    };
    let r = critical_twist(&o, &mut |p| {
        eprintln!(
            "tau = {}pi: {} ({}, {} contact sites)",
            p.tau_over_pi,
            if p.departed {
                "left straight"
            } else {
                "straight"
            },
            p.shape,
            p.contacts
        )
    })
    .expect("bisection");
    let (lo, hi) = r.departure.expect("a bracket");
    eprintln!("bracket [{lo}, {hi}]pi, Greenhill {want:.4}pi");
    assert!(
        lo <= want && want <= hi,
        "Greenhill's {want:.4}pi outside the bracket [{lo}, {hi}]pi"
    );
}

/// Strands that repel do not cross: a short tweezers' rod (3 cm, 40
/// points, 0.5 dyn, six turns over 120 s) keeps Lk with the turns its
/// triads make, within 0.1 turns, while it winds into a loop and a
/// plectoneme; with the repulsion off (the paper's rod, which passes
/// through itself) Lk falls two turns behind at a crossing.
#[test]
fn strands_that_repel_keep_the_linking_number_the_turns_make() {
    let scene = |diameter: f64| {
        let mut s = ibrod::scene::Scene::load("tweezers").expect("preset");
        for set in [
            "rod.length=3.0".to_string(),
            "rod.points=40".to_string(),
            "ends.end.force=[0.0, 0.0, 0.5]".to_string(),
            "ends.end.turns=6.0".to_string(),
            "ends.end.turn_time=120.0".to_string(),
            format!("ends.contact_diameter={diameter}"),
        ] {
            s.set(&set).expect("set");
        }
        s.validate().expect("valid").model
    };
    let mut worst = [0.0f64; 2];
    for (k, diameter) in [0.1, 0.0].into_iter().enumerate() {
        let config = scene(diameter);
        // Stepped as a run steps `time.step = "auto"`: the estimate
        // evaluated along the run, its energy monitor told the energy less
        // the loads' work.
        let mut policy = ibrod::time_step::StepPolicy::default();
        let auto = ibrod::time_step::TimeStep::auto();
        let mut model = Model::new(config);
        let (lk0, turns0, _) = linking_and_turns(&model);
        let mut sample = 1;
        while model.time() < 130.0 {
            let dt = policy.next(&auto, &model);
            model.step(dt);
            let energy = model.elastic_energy().total() - model.end_work();
            policy.observe(energy);
            if model.time() >= 2.0 * sample as f64 {
                let (lk, turns, wr) = linking_and_turns(&model);
                let gap = (lk - lk0) - (turns - turns0);
                worst[k] = worst[k].max(gap.abs());
                if sample % 5 == 0 {
                    eprintln!(
                        "d = {diameter}: t = {:.0} s, Lk - turns {gap:.4}, Wr {wr:.3}",
                        model.time()
                    );
                }
                sample += 1;
            }
        }
        assert!(model.is_finite());
    }
    eprintln!(
        "|Lk - turns| at most {} with repulsion, {} without",
        worst[0], worst[1]
    );
    assert!(
        worst[0] < 0.1,
        "with repulsion Lk left the turns by {}",
        worst[0]
    );
    assert!(
        worst[1] > 1.5,
        "without it the strands crossed: {}",
        worst[1]
    );
}
