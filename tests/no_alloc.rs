//! A step of the loop scene at 64³ with 120 points allocates nothing, in
//! any scheme, and in either engine
//! (solvers own their plans and scratch); nor does the settle rule's
//! sample at a window boundary.
//!
//! Only allocations by the threads of the pool under test are counted: the
//! threads of a pool dropped earlier exit in the background, and their
//! thread-local destructors (crossbeam-epoch's handle) allocate, which on a
//! loaded machine fell inside a later counting window.

use ibrod::model::{Model, ModelConfig, Scheme};
use ibrod::rod::RodMaterial;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
/// The pool under test (its threads carry its number).
static POOL: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static THREAD_POOL: Cell<usize> = const { Cell::new(usize::MAX) };
}

fn count() {
    // `try_with`: a thread being torn down has no thread-locals left.
    let ours = THREAD_POOL
        .try_with(|p| p.get() == POOL.load(Ordering::Relaxed))
        .unwrap_or(false);
    if ours {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

/// A pool of `threads` threads whose allocations are counted (and no
/// earlier pool's).
fn counted_pool(threads: usize) -> rayon::ThreadPool {
    let id = POOL.fetch_add(1, Ordering::SeqCst) + 1;
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .start_handler(move |_| THREAD_POOL.with(|p| p.set(id)))
        .build()
        .expect("pool")
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn no_step_allocates() {
    a_64_cubed_step_of_the_loop_scene_does_not_allocate_in_any_scheme();
    a_step_of_the_closed_twisted_ring_does_not_allocate();
    a_creeping_flow_step_does_not_allocate_in_any_scheme();
    the_automatic_step_evaluates_its_estimate_without_allocating();
    a_sample_of_the_settle_rule_does_not_allocate();
}

fn a_64_cubed_step_of_the_loop_scene_does_not_allocate_in_any_scheme() {
    for (scheme, threads) in [
        (Scheme::Euler, 1),
        (Scheme::Euler, 2),
        (Scheme::Midpoint, 1),
        (Scheme::Midpoint, 2),
        (Scheme::Trapezoidal, 1),
        (Scheme::Trapezoidal, 2),
    ] {
        let config = ModelConfig {
            material: RodMaterial {
                intrinsic: glam::DVec3::new(0.0, 0.0, 4.0 * std::f64::consts::PI),
                ..RodMaterial::default()
            },
            scheme,
            ..ModelConfig::default()
        };
        let pool = counted_pool(threads);
        let counts: Vec<usize> = pool.install(|| {
            let mut model = Model::new(config);
            // Warm-up: the first steps start the pool's threads.
            model.step(0.01);
            model.step(0.01);
            (0..10)
                .map(|_| {
                    let before = ALLOCATIONS.load(Ordering::SeqCst);
                    model.step(0.01);
                    ALLOCATIONS.load(Ordering::SeqCst) - before
                })
                .collect()
        });
        eprintln!("{scheme:?}, {threads} thread(s): allocations per step {counts:?}");
        assert!(
            counts.iter().all(|&c| c == 0),
            "{scheme:?}, {threads} thread(s): allocations per step {counts:?}"
        );
    }
}

/// A closed twisted ring. Run from the one test of this file:
/// with two tests, the harness's own allocations on finishing the first
/// (its report) can fall inside the second's counting window.
fn a_step_of_the_closed_twisted_ring_does_not_allocate() {
    for scheme in Scheme::ALL {
        closed_ring_counts(scheme);
    }
}

fn closed_ring_counts(scheme: Scheme) {
    use ibrod::model::RodGeometry;
    let config = ModelConfig {
        scheme,
        grid: ibrod::grid::Grid::new(32, 10.0),
        geometry: RodGeometry {
            length: 5.0 * std::f64::consts::PI,
            points: 100,
            perturbation: 1e-3,
            closed: true,
            ring_twist_turns: 5.0,
            ..RodGeometry::default()
        },
        ..ModelConfig::default()
    };
    let pool = counted_pool(1);
    let counts: Vec<usize> = pool.install(|| {
        let mut model = Model::new(config);
        model.step(0.01);
        model.step(0.01);
        (0..10)
            .map(|_| {
                let before = ALLOCATIONS.load(Ordering::SeqCst);
                model.step(0.01);
                ALLOCATIONS.load(Ordering::SeqCst) - before
            })
            .collect()
    });
    assert!(
        counts.iter().all(|&c| c == 0),
        "{scheme:?}: allocations per step {counts:?}"
    );
}

/// The loop scene's rod in creeping flow, unbounded (the pairwise solver
/// keeps its source blocks) and in the periodic box of 32³ (the Fourier
/// solve keeps its transforms and spectra); with two threads its ends held,
/// pulled and turned and a body force on it (the loads of the ends and the
/// work they do, in every scheme). Run from the one test of this file (see
/// above).
fn a_creeping_flow_step_does_not_allocate_in_any_scheme() {
    use ibrod::model::FluidModel;
    use ibrod::rod::ends::{EndCondition, EndKind, Ends};
    for (fluid_model, scheme, threads) in [FluidModel::Stokes, FluidModel::StokesPeriodic]
        .into_iter()
        .flat_map(|m| {
            [
                (Scheme::Euler, 1),
                (Scheme::Euler, 2),
                (Scheme::Midpoint, 1),
                (Scheme::Midpoint, 2),
                (Scheme::Trapezoidal, 1),
                (Scheme::Trapezoidal, 2),
            ]
            .map(|(s, t)| (m, s, t))
        })
    {
        let config = ModelConfig {
            grid: ibrod::grid::Grid::new(32, 10.0),
            material: RodMaterial {
                intrinsic: glam::DVec3::new(0.0, 0.0, 4.0 * std::f64::consts::PI),
                ..RodMaterial::default()
            },
            fluid_model,
            blob: 0.27,
            scheme,
            ends: if threads == 2 {
                Ends {
                    start: EndCondition {
                        kind: EndKind::Clamped,
                        ..EndCondition::default()
                    },
                    end: EndCondition {
                        kind: EndKind::Driven,
                        speed: glam::DVec3::new(0.0, 0.0, 0.1),
                        turns: 2.0,
                        turn_time: 1.0,
                        force: glam::DVec3::new(0.0, 0.0, 1.0),
                        ramp: 0.5,
                        ..EndCondition::default()
                    },
                    body_force: glam::DVec3::new(0.0, -0.1, 0.0),
                    ..Ends::default()
                }
            } else {
                Ends::default()
            },
            ..ModelConfig::default()
        };
        let pool = counted_pool(threads);
        let counts: Vec<usize> = pool.install(|| {
            let mut model = Model::new(config);
            // Warm-up: a step's tasks are so short that the second thread
            // may not steal one for a while, and a thread's first steal
            // can allocate once (seen as a single allocation in one of ten
            // steps after a two-step warm-up): every thread runs a job,
            // then 50 steps run before counting.
            rayon::broadcast(|_| ());
            for _ in 0..50 {
                model.step(1e-3);
            }
            (0..10)
                .map(|_| {
                    let before = ALLOCATIONS.load(Ordering::SeqCst);
                    model.step(1e-3);
                    ALLOCATIONS.load(Ordering::SeqCst) - before
                })
                .collect()
        });
        eprintln!(
            "{fluid_model}, {scheme:?}, {threads} thread(s): allocations per step {counts:?}"
        );
        assert!(
            counts.iter().all(|&c| c == 0),
            "{fluid_model}, {scheme:?}, {threads} thread(s): allocations per step {counts:?}"
        );
    }
}

/// The step at the limit's policy (`time.step = "limit"`): choosing each
/// step and evaluating the linear estimate again along the run (a power iteration with the
/// engine's response, warm started from the last evaluation's mode) runs on
/// buffers built at its first evaluation, with every engine and scheme.
fn the_automatic_step_evaluates_its_estimate_without_allocating() {
    use ibrod::model::FluidModel;
    use ibrod::time_step::{StepPolicy, TimeStep};
    for fluid_model in FluidModel::ALL {
        for (scheme, threads) in [
            (Scheme::Euler, 1),
            (Scheme::Midpoint, 2),
            (Scheme::Trapezoidal, 1),
        ] {
            let config = ModelConfig {
                grid: ibrod::grid::Grid::new(16, 10.0),
                kernel_cells: 1,
                material: RodMaterial {
                    intrinsic: glam::DVec3::new(0.0, 0.0, 4.0 * std::f64::consts::PI),
                    ..RodMaterial::default()
                },
                fluid_model,
                blob: 0.9,
                scheme,
                ..ModelConfig::default()
            };
            let pool = counted_pool(threads);
            let (allocations, evaluations) = pool.install(|| {
                let mut model = Model::new(config);
                let mut policy = StepPolicy::default();
                let step = TimeStep::limit();
                rayon::broadcast(|_| ());
                // Two evaluations (steps 0 and 50) fill every buffer.
                for _ in 0..60 {
                    let dt = policy.next(&step, &model);
                    model.step(dt);
                    policy.observe(model.elastic_energy().total());
                }
                let first = policy.estimate().map(|e| e.at_step);
                let before = ALLOCATIONS.load(Ordering::SeqCst);
                let mut evaluations = 0;
                let mut at = first;
                for _ in 0..240 {
                    let dt = policy.next(&step, &model);
                    let now = policy.estimate().map(|e| e.at_step);
                    evaluations += usize::from(now != at);
                    at = now;
                    model.step(dt);
                    policy.observe(model.elastic_energy().total());
                }
                (ALLOCATIONS.load(Ordering::SeqCst) - before, evaluations)
            });
            eprintln!(
                "limit, {fluid_model}, {scheme:?}, {threads} thread(s): {allocations} allocations over 240 steps and {evaluations} evaluations"
            );
            assert!(
                evaluations > 0,
                "{fluid_model}, {scheme:?}: no evaluation counted"
            );
            assert_eq!(
                allocations, 0,
                "limit, {fluid_model}, {scheme:?}, {threads} thread(s): {allocations} allocations"
            );
        }
    }
}

/// The settle rule's sample at a window boundary (the elastic and kinetic
/// energies, the exact writhe, the points) and its report, on a 32³ grid.
/// Run from the one test of this file (see above).
fn a_sample_of_the_settle_rule_does_not_allocate() {
    use ibrod::settle::{Sample, SettleRule, SettleState};
    fn sample(m: &Model) -> Sample<'_> {
        Sample {
            elastic: m.elastic_energy().total(),
            writhe: ibrod::diagnostics::rod_writhe(m.rod()),
            points: &m.rod().positions,
            kinetic: m.kinetic_energy().unwrap_or(0.0),
        }
    }
    let config = ModelConfig {
        grid: ibrod::grid::Grid::new(32, 10.0),
        ..ModelConfig::default()
    };
    let rule = SettleRule {
        tolerance: 1e-3,
        window: 1.0,
    };
    let pool = counted_pool(1);
    let counts: Vec<usize> = pool.install(|| {
        let mut model = Model::new(config);
        let mut state = SettleState::start(&sample(&model), config.geometry.length);
        model.step(0.01);
        model.step(0.01);
        (0..10)
            .map(|_| {
                model.step(0.01);
                let before = ALLOCATIONS.load(Ordering::SeqCst);
                state.observe(&rule, &sample(&model));
                let report = state.report(&rule);
                let n = ALLOCATIONS.load(Ordering::SeqCst) - before;
                assert!(report.samples > 0);
                n
            })
            .collect()
    });
    assert!(
        counts.iter().all(|&c| c == 0),
        "allocations per settle sample {counts:?}"
    );
}
