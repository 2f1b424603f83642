//! Stiff and extreme cases, the non-finite/runaway guard and `time.step = "auto"`.
//! Each case either runs to its end with bounded energy or stops through the
//! guard with its message; no NaN or infinity ever reaches a recording.

use crate::common;

use ibrod::error::SimError;
use ibrod::playback::read_recording;
use ibrod::run::{run_scene, RunOptions};
use ibrod::scene::Scene;
use std::process::Command;

/// Runs the loop preset at 32³ (c = h = 0.3125 cm) with `sets`, recording
/// MCAP and Rerun, and checks the outcome and the files.
fn extreme(sets: &[&str], until: f64) -> Result<f64, String> {
    let mut scene = Scene::load("loop").expect("preset");
    for s in [
        "fluid.grid=32",
        "kernel.width=0.3125",
        "rod.points=60",
        "record.every=5",
        // The seed these cases were set with (Table I's).
        "rod.perturbation=1e-4",
    ] {
        scene.set(s).expect("base set");
    }
    for s in sets {
        scene.set(s).unwrap_or_else(|e| panic!("{s}: {e}"));
    }
    let scene = scene.validate().unwrap_or_else(|e| panic!("{sets:?}: {e}"));
    let dir = common::tempdir();
    let outputs = vec![dir.path().join("x.mcap"), dir.path().join("x.rrd")];
    let opts = RunOptions {
        until: Some(until),
        outputs: outputs.clone(),
        ..RunOptions::default()
    };
    let result = run_scene(&scene, &opts, None);
    for p in &outputs {
        let rec = read_recording(p).unwrap_or_else(|e| panic!("{sets:?}: {e}"));
        assert!(!rec.truncated, "{sets:?}: {} not finished", p.display());
        assert!(
            !rec.scalars.is_empty() && !rec.geometry.is_empty(),
            "{sets:?}: empty recording"
        );
        for row in &rec.scalars {
            assert!(
                row.energies().is_some() && row.recorded().all(|(_, v)| v.is_finite()),
                "{sets:?}: non-finite energy recorded"
            );
        }
        for g in &rec.geometry {
            assert!(
                g.positions.iter().all(|x| x.is_finite()),
                "{sets:?}: non-finite position recorded"
            );
        }
    }
    match result {
        Ok((s, _)) => {
            assert!(
                s.energies.total().is_finite() && s.energies.total() < 1e4,
                "{sets:?}: energy {}",
                s.energies.total()
            );
            Ok(s.energies.total())
        }
        Err(e @ SimError::Unstable { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("time.step"), "{msg}");
            Err(msg)
        }
        Err(e) => panic!("{sets:?}: {e}"),
    }
}

#[test]
fn stiff_rods_run_with_the_automatic_step() {
    extreme(
        &[
            "rod.shear_modulus=5400",
            "rod.stretch_modulus=5400",
            "time.step=\"auto\"",
        ],
        0.3,
    )
    .expect("b = 5400 is stable with auto");
    extreme(
        &[
            "rod.shear_modulus=540",
            "rod.stretch_modulus=540",
            "time.step=\"auto\"",
        ],
        0.5,
    )
    .expect("b = 540 is stable with auto");
}

#[test]
fn viscosity_from_1e_minus_3_to_1e3() {
    extreme(&["fluid.viscosity=0.001", "time.step=\"auto\""], 0.5).expect("μ = 1e-3");
    extreme(&["fluid.viscosity=1000", "time.step=\"auto\""], 5.0).expect("μ = 1e3");
    extreme(&["fluid.viscosity=1000", "time.step=0.05"], 2.0).expect("μ = 1e3, fixed step");
}

#[test]
fn high_twist_high_curvature_and_anisotropy() {
    extreme(&["rod.twist=\"10pi\"", "time.step=\"auto\""], 0.5).expect("τ = 10π");
    extreme(&["rod.curvature=[5.0, 0.0]", "time.step=\"auto\""], 0.5).expect("κ = 5");
    extreme(
        &[
            "rod.bending_modulus=[3.0, 0.3]",
            "rod.curvature=[1.0, 0.0]",
            "rod.twist=\"1pi\"",
            "time.step=\"auto\"",
        ],
        0.5,
    )
    .expect("a1/a2 = 10");
}

#[test]
fn long_rods_many_points_and_a_fine_grid() {
    extreme(&["rod.length=8.5", "time.step=\"auto\""], 0.3).expect("rod nearly as long as the box");
    extreme(&["rod.points=960", "time.step=\"auto\""], 0.1).expect("960 points");
    extreme(
        &[
            "fluid.grid=128",
            "kernel.width=0.078125",
            "rod.points=120",
            "time.step=\"auto\"",
        ],
        0.004,
    )
    .expect("128³");
}

#[test]
fn a_too_large_step_is_stopped_by_the_guard_with_a_usable_message() {
    let msg = extreme(&["time.step=0.3"], 30.0).expect_err("dt = 0.3 must be unstable");
    assert!(
        msg.contains("unstable at step") && msg.contains("estimated stable time step"),
        "{msg}"
    );
}

#[test]
fn the_cli_exits_1_on_instability_and_finishes_the_files() {
    let dir = common::tempdir();
    let out = Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .current_dir(dir.path())
        .args([
            "run",
            "loop",
            "--set",
            "fluid.grid=32",
            "--set",
            "kernel.width=0.3125",
            "--set",
            "time.step=0.3",
        ])
        .args(["--out", "u.mcap", "--out", "u.rrd", "--quiet"])
        .output()
        .expect("spawn");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unstable at step") && err.contains("--set time.step="),
        "{err}"
    );
    for f in ["u.mcap", "u.rrd"] {
        let rec = read_recording(&dir.path().join(f)).expect("readable");
        assert!(!rec.truncated);
        assert!(
            rec.run_error
                .as_deref()
                .is_some_and(|e| e.contains("unstable")),
            "{f}: {:?}",
            rec.run_error
        );
    }
}

/// The loop scene on 32³ at `time.step = step`, run to 1 s: its scene and
/// summary.
fn loop_32_for_a_second(step: &str) -> (ibrod::scene::ValidScene, ibrod::simulation::RunSummary) {
    let mut scene = Scene::load("loop").expect("preset");
    for s in [
        "fluid.grid=32",
        "kernel.width=0.3125",
        &format!("time.step={step}"),
    ] {
        scene.set(s).expect("set");
    }
    let scene = scene.validate().expect("valid");
    let (s, _) = run_scene(
        &scene,
        &RunOptions {
            until: Some(1.0),
            ..RunOptions::default()
        },
        None,
    )
    .expect("runs");
    (scene, s)
}

#[test]
fn the_automatic_step_stays_below_the_estimate_and_is_reported() {
    let (scene, s) = loop_32_for_a_second("auto");
    let estimate = ibrod::time_step::stable_time_step(&scene.model);
    assert!(s.dt_range.1 <= estimate * ibrod::time_step::AUTO_SAFETY * (1.0 + 1e-12));
    assert!(s.dt_range.0 > 0.0 && s.time >= 1.0 - s.dt_range.1);
}

#[test]
fn the_step_at_the_limit_stays_below_its_estimate_and_above_the_automatic_step() {
    let (scene, s) = loop_32_for_a_second("limit");
    let estimate = ibrod::time_step::linear_stable_step(&scene.model);
    let auto = ibrod::time_step::AUTO_SAFETY * ibrod::time_step::stable_time_step(&scene.model);
    // The estimate is evaluated again along the run; at μ = 0.01 it is the
    // fluid's inertia, which the rod's shape hardly changes.
    assert!(s.dt_range.1 <= estimate * ibrod::time_step::LIMIT_SAFETY * 1.02);
    assert!(s.dt_range.0 > 0.0 && s.time >= 1.0 - s.dt_range.1);
    // Here the fitted estimate is several times below the limit.
    assert!(
        s.dt_range.0 > 2.0 * auto,
        "{:?} against auto's {auto}",
        s.dt_range
    );
}

/// The automatic step of the two Crank-Nicolson schemes at μ = 100 on the
/// grid holds over 3000 steps: their limit is the inertial one however
/// viscous the fluid, which 300-step probes overstate (without the cap of
/// `INERTIAL_CAP` the midpoint scheme's step ran into an instability that
/// saturates below the guard).
#[test]
fn the_automatic_step_of_the_crank_nicolson_schemes_holds_at_high_viscosity() {
    use ibrod::model::{FluidModel, Scheme};
    use ibrod::study::stability::{probe, Probe, StabilityCase};
    for scheme in [Scheme::Midpoint, Scheme::Trapezoidal] {
        let case = StabilityCase {
            modulus: 54.0,
            viscosity: 100.0,
            grid: 16,
            kernel_cells: 1,
            scheme,
            fluid_model: FluidModel::NavierStokes,
            ring: false,
        };
        assert!(
            probe(&case, Probe::Auto(1.0), 3000).expect("probe"),
            "{scheme:?}: the automatic step is unstable over 3000 steps"
        );
    }
}

/// A quick subset of the stability maps: in each case the step at the
/// limit (`time.step = "limit"`: the linear estimate evaluated along the
/// run) keeps 3000 steps of its scene (`ibrod stability`'s probe; 10 000
/// where the instability grows slowly) stable and 1.5 times it does not,
/// i.e. its margin (the factor on it at which the run turns unstable) lies
/// in [1, 1.5]. Every engine and every scheme, the inertial and the viscous
/// limit, 16³ and 32³, the loop scene and the closed ring.
#[test]
fn the_step_at_the_limit_is_within_one_and_a_half_times_below_the_limit() {
    use ibrod::model::{FluidModel, Scheme};
    use ibrod::study::stability::{probe, Probe, StabilityCase, TIGHT_MARGIN};
    use FluidModel::{NavierStokes, Stokes, StokesPeriodic};
    let case = |scheme, modulus, viscosity, grid, fluid_model, ring| StabilityCase {
        modulus,
        viscosity,
        grid,
        kernel_cells: 1,
        scheme,
        fluid_model,
        ring,
    };
    const STEPS: u64 = 3000;
    let mut cases = Vec::new();
    for scheme in Scheme::ALL {
        // The grid: the inertial limit, at 16³ and 32³; Table I's soft rod
        // at μ = 0.01, whose triads spin fast as its twist is released (the
        // turn limit) ...
        cases.push((case(scheme, 54.0, 0.01, 32, NavierStokes, false), STEPS));
        cases.push((case(scheme, 540.0, 1.0, 16, NavierStokes, false), STEPS));
        cases.push((case(scheme, 5400.0, 0.01, 32, NavierStokes, false), STEPS));
        // ... and at high viscosity: euler's drag limit; the inertial one of
        // the Crank-Nicolson schemes, above which the viscous modes grow
        // slowly (3000 steps at μ = 100 do not show it, 10 000 do).
        cases.push(match scheme {
            Scheme::Euler => (case(scheme, 54.0, 100.0, 16, NavierStokes, false), STEPS),
            _ => (case(scheme, 54.0, 100.0, 16, NavierStokes, false), 10_000),
        });
        // Creeping flow, unbounded and in the box; the soft rod in the box,
        // whose limit falls as it deforms (300 steps do not show it: the
        // step at the limit follows, a fixed step at 1.5 times it fails).
        cases.push((case(scheme, 54.0, 1.0, 32, Stokes, false), STEPS));
        cases.push((case(scheme, 540.0, 1.0, 16, StokesPeriodic, false), STEPS));
        cases.push((case(scheme, 54.0, 1.0, 16, StokesPeriodic, false), STEPS));
    }
    // The closed ring, one engine each.
    cases.push((
        case(Scheme::Euler, 54.0, 1.0, 16, NavierStokes, true),
        STEPS,
    ));
    cases.push((case(Scheme::Midpoint, 54.0, 1.0, 32, Stokes, true), STEPS));
    cases.push((
        case(Scheme::Trapezoidal, 54.0, 1.0, 16, StokesPeriodic, true),
        STEPS,
    ));
    let mut failures = Vec::new();
    for (c, steps) in &cases {
        let safe = probe(c, Probe::Limit(1.0), *steps).expect("probe");
        let tight = !probe(c, Probe::Limit(TIGHT_MARGIN), *steps).expect("probe");
        if !(safe && tight) {
            failures.push(format!(
                "{c:?}: the step at the limit {}",
                if safe {
                    "is stable at 1.5x"
                } else {
                    "is unstable"
                }
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The step at the limit's estimate, evaluated again along the run and
/// warm started from the mode it found, and its energy monitor, go into the
/// checkpoint: a run resumed after an evaluation takes the same steps as one
/// that never stopped, with one thread or two, and the two thread counts
/// agree.
#[test]
fn a_run_with_the_step_at_the_limit_resumes_bit_identically_across_its_evaluations() {
    use ibrod::checkpoint;
    use ibrod::simulation::CheckpointPlan;
    let scene = common::preset_with(
        "loop",
        &[
            "fluid.grid=16",
            "kernel.width=0.625",
            "rod.points=24",
            "fluid.viscosity=10",
            "time.scheme=euler",
            "time.step=limit",
        ],
        &[],
    );
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            let dir = common::tempdir();
            let plan = |name: &str| CheckpointPlan {
                path: dir.path().join(name),
                schedule: ibrod::simulation::Schedule::Never,
                outputs: Vec::new(),
                summary_json: None,
            };
            let first = RunOptions {
                steps: Some(75),
                until: Some(1e9),
                checkpoint: Some(plan("a.ckpt")),
                ..RunOptions::default()
            };
            run_scene(&scene, &first, None).expect("first part");
            let c = checkpoint::read(&dir.path().join("a.ckpt")).expect("checkpoint");
            let e = c
                .header
                .step_estimate
                .clone()
                .expect("the estimate is kept");
            assert_eq!(e.at_step, 50, "evaluated at 0 and 50");
            assert!(!e.mode_bits.is_empty());
            let resumed = RunOptions {
                steps: Some(160),
                until: Some(1e9),
                resume: Some(c),
                checkpoint: Some(plan("b.ckpt")),
                ..RunOptions::default()
            };
            let (s1, _) = run_scene(&scene, &resumed, None).expect("resumed");
            let whole = RunOptions {
                steps: Some(160),
                until: Some(1e9),
                checkpoint: Some(plan("c.ckpt")),
                ..RunOptions::default()
            };
            let (s2, _) = run_scene(&scene, &whole, None).expect("whole");
            let b = checkpoint::read(&dir.path().join("b.ckpt")).expect("b");
            let w = checkpoint::read(&dir.path().join("c.ckpt")).expect("c");
            assert!(
                b.state == w.state,
                "{threads} threads: the resumed state differs"
            );
            assert_eq!(b.header.step_estimate, w.header.step_estimate);
            assert_eq!(s1.dt_range, s2.dt_range);
            (w.state, s2.time.to_bits())
        })
    };
    let (one, t1) = run(1);
    let (two, t2) = run(2);
    assert!(one == two && t1 == t2, "one and two threads differ");
}

/// The step at which the guard stops the creeping-flow straight rod at a
/// fixed step three times its limit (the energy rises about 1.9× a step),
/// with `growth` as the guard's fast-rise factor, and the guard's message.
fn stopped_at(growth: f64) -> (u64, String) {
    let mut scene = Scene::load("straight").expect("preset");
    for s in ["fluid.model=stokes", "time.step=4.7e-4"] {
        scene.set(s).expect("set");
    }
    let scene = scene.validate().expect("valid");
    let opts = RunOptions {
        until: Some(1.0),
        ..RunOptions::default()
    };
    let mut sim = ibrod::run::simulation(&scene, &opts).expect("simulation");
    sim.guard.growth_factor = growth;
    match sim.run(&scene.run_facts(), &mut [], None) {
        Err(e @ SimError::Unstable { step, .. }) => (step, e.to_string()),
        other => panic!("not stopped by the guard: {:?}", other.map(|s| s.steps)),
    }
}

/// A fast rise stops a run at once: the energy of a rod in a viscous fluid
/// only falls, so a rise of 10× within five steps is the scheme's blow-up,
/// stopped there rather than when the energy passes 1000× its start; the
/// advice names a step the scene accepts.
#[test]
fn the_guard_stops_a_fast_rise_before_the_energy_cap_would() {
    let (fast, message) = stopped_at(10.0);
    let (capped, _) = stopped_at(f64::INFINITY);
    assert!(
        fast + 3 < capped,
        "the rise stopped the run at step {fast}, the cap alone at {capped}"
    );
    assert!(message.contains("the total energy rose"), "{message}");
    let advice = message
        .split("--set time.step=")
        .nth(1)
        .and_then(|rest| rest.split([' ', ')']).next())
        .expect("a time step advised");
    let mut scene = Scene::load("straight").expect("preset");
    scene.set("fluid.model=stokes").expect("set");
    scene
        .set(&format!("time.step={advice}"))
        .and_then(|_| scene.validate())
        .unwrap_or_else(|e| panic!("the advice {advice} is refused: {e}"));
}
